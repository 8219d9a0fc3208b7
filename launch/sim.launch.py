"""Simulator + valve controller (topic profile "sim"), for a ROS 2 Jazzy install.

    ros2 launch mike_ros sim.launch.py                      # real time, Mike at 0.55 MPa
    ros2 launch mike_ros sim.launch.py time_mode:=lockstep  # deterministic, as fast as possible; sim time
    ros2 launch mike_ros sim.launch.py model:=simplest

``use_sim_time`` (true | false | auto) goes to every node; ``auto`` (the default) is true exactly for
``time_mode:=lockstep``, where the sim is the graph's clock. Which node gets which parameters is decided
by :func:`mike_ros.launch_config.sim_graph` (tested without ``launch``).
"""

import os


def _nodes(context):
    from ament_index_python.packages import get_package_share_directory
    from launch_ros.actions import Node

    from mike_ros.launch_config import SIM_ARGUMENTS, sim_graph

    config = os.path.join(get_package_share_directory("mike_ros"), "config")
    args = {name: context.launch_configurations[name] for name in SIM_ARGUMENTS}
    return [Node(package="mike_ros", executable=n["executable"], name=n["name"], output="screen",
                 parameters=n["parameters"]) for n in sim_graph(config, **args)]


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    from mike_ros.launch_config import SIM_ARGUMENTS

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, (default, description) in SIM_ARGUMENTS.items()]
        + [OpaqueFunction(function=_nodes)])
