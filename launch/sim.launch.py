"""Simulator + valve controller (topic profile "sim"), for a ROS 2 Jazzy install.

    ros2 launch mike_ros sim.launch.py                      # real time, Mike at 0.55 MPa
    ros2 launch mike_ros sim.launch.py time_mode:=lockstep  # deterministic, as fast as possible
    ros2 launch mike_ros sim.launch.py model:=simplest
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("mike_ros"), "config")
    return LaunchDescription([
        DeclareLaunchArgument("time_mode", default_value="realtime", description="realtime or lockstep"),
        DeclareLaunchArgument("model", default_value="mike", description="mike or simplest"),
        DeclareLaunchArgument("pressure_mpa", default_value="0.55", description="regulator pressure [MPa]"),
        Node(package="mike_ros", executable="sim", name="mike_sim", output="screen",
             parameters=[os.path.join(config, "sim.yaml"),
                         {"time_mode": LaunchConfiguration("time_mode"), "model": LaunchConfiguration("model"),
                          "pressure_mpa": LaunchConfiguration("pressure_mpa")}]),
        Node(package="mike_ros", executable="controller", name="mike_controller", output="screen",
             parameters=[os.path.join(config, "controller.yaml"), os.path.join(config, "topics_sim.yaml")]),
    ])
