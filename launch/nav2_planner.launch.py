"""
Launch mpa_planner as a Nav2 planner server beside Nav2 (see docs/nav2.md).

``lifecycle_planner_node`` named ``planner_server`` in namespace ``namespace`` (default ``mpa``:
its actions are ``/mpa/compute_path_to_pose`` and ``/mpa/compute_path_through_poses``), with
``config/nav2_params.yaml`` (or ``params_file:=...``), brought up by its own
``nav2_lifecycle_manager`` when that package is installed (``use_lifecycle_manager:=false``
leaves it unconfigured for another manager). A ``params_file`` that does not exist is an error.
"""

import os

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _have(package: str) -> bool:
    try:
        get_package_share_directory(package)
        return True
    except PackageNotFoundError:
        return False


def _check_params(context):
    path = context.launch_configurations["params_file"]
    if not os.path.isfile(path):  # not a warning and the defaults (which never see the costmap)
        raise RuntimeError(f"params_file:={path}: no such file")
    return []


def generate_launch_description():
    params = LaunchConfiguration("params_file")
    namespace = LaunchConfiguration("namespace")
    default_params = os.path.join(
        get_package_share_directory("mpa_planner"), "config", "nav2_params.yaml"
    )
    actions = [
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="YAML with planner_server and lifecycle_manager_mpa"),
        DeclareLaunchArgument("namespace", default_value="mpa",
                              description="namespace of the planner's actions and services"),
        DeclareLaunchArgument("use_sim_time", default_value="false"),
        DeclareLaunchArgument("use_lifecycle_manager", default_value="true",
                              description="bring the node up with its own lifecycle manager"),
        OpaqueFunction(function=_check_params),
        Node(
            package="mpa_planner",
            executable="lifecycle_planner_node",
            name="planner_server",
            namespace=namespace,
            output="screen",
            parameters=[params, {"use_sim_time": LaunchConfiguration("use_sim_time")}],
        ),
    ]
    if _have("nav2_lifecycle_manager"):
        actions.append(Node(
            package="nav2_lifecycle_manager",
            executable="lifecycle_manager",
            name="lifecycle_manager_mpa",
            namespace=namespace,
            output="screen",
            parameters=[params, {"use_sim_time": LaunchConfiguration("use_sim_time")}],
            condition=IfCondition(LaunchConfiguration("use_lifecycle_manager")),
        ))
    else:
        actions.append(LogInfo(msg="nav2_lifecycle_manager is not installed: configure and "
                                   "activate planner_server yourself (ros2 lifecycle set)"))
    return LaunchDescription(actions)
