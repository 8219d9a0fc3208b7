"""Valve controller for the real robot (topic profile "hardware"), for a ROS 2 Jazzy install.

The robot's I/O driver publishes mike_ros/msg/FootSwitches on /mike/io/foot_switches and applies
mike_ros/msg/ValveCommand from /mike/io/valves (see config/topics_hardware.yaml). No simulator runs.

    ros2 launch mike_ros hardware.launch.py
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("mike_ros"), "config")
    return LaunchDescription([
        Node(package="mike_ros", executable="controller", name="mike_controller", output="screen",
             parameters=[os.path.join(config, "controller.yaml"), os.path.join(config, "topics_hardware.yaml")]),
    ])
