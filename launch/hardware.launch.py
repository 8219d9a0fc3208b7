"""Valve controller for the real robot (topic profile "hardware"), for a ROS 2 Jazzy install.

The robot's I/O driver publishes mike_ros/msg/FootSwitches on /mike/io/foot_switches and applies
mike_ros/msg/ValveCommand from /mike/io/valves (see config/topics_hardware.yaml). No simulator runs.

    ros2 launch mike_ros hardware.launch.py                    # wall clock (the driver's stamps)
    ros2 launch mike_ros hardware.launch.py use_sim_time:=true # e.g. against a replayed bag with --clock
"""

import os


def _nodes(context):
    from ament_index_python.packages import get_package_share_directory
    from launch_ros.actions import Node

    from mike_ros.launch_config import HARDWARE_ARGUMENTS, hardware_graph

    config = os.path.join(get_package_share_directory("mike_ros"), "config")
    args = {name: context.launch_configurations[name] for name in HARDWARE_ARGUMENTS}
    return [Node(package="mike_ros", executable=n["executable"], name=n["name"], output="screen",
                 parameters=n["parameters"]) for n in hardware_graph(config, **args)]


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    from mike_ros.launch_config import HARDWARE_ARGUMENTS

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, (default, description) in HARDWARE_ARGUMENTS.items()]
        + [OpaqueFunction(function=_nodes)])
