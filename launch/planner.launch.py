"""Launch planner_node with config/params.yaml (or ``params_file:=...``)."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default_params = os.path.join(
        get_package_share_directory("mpa_planner"), "config", "params.yaml"
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "params_file",
                default_value=default_params,
                description="YAML file with planner_node parameters",
            ),
            Node(
                package="mpa_planner",
                executable="planner_node",
                name="planner_node",
                output="screen",
                parameters=[LaunchConfiguration("params_file")],
            ),
        ]
    )
