"""
Launch planner_node with config/params.yaml (or ``params_file:=...``).

``scene:=1a`` (a built-in scene: a start and obstacles) overrides the file's ``scene``; a
``params_file`` that does not exist is an error, not a silent fall-back to the defaults.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node


def _node(context):
    params = context.launch_configurations["params_file"]
    if not os.path.isfile(params):
        raise RuntimeError(f"params_file:={params}: no such file")
    overrides = {}
    scene = context.launch_configurations.get("scene", "")
    if scene:
        overrides["scene"] = scene
    return [
        Node(
            package="mpa_planner",
            executable="planner_node",
            name="planner_node",
            output="screen",
            parameters=[params] + ([overrides] if overrides else []),
        )
    ]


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
            DeclareLaunchArgument(
                "scene",
                default_value="",
                description="a built-in scene (1a 1b 1c 4a 4b 4c) instead of the file's; "
                "'' keeps it",
            ),
            OpaqueFunction(function=_node),
        ]
    )
