"""The package is installed where `ros2 run` and `ros2 launch` look for it."""
import os

from ros_harness import require_ros

require_ros()

from ament_index_python.packages import get_package_prefix, get_package_share_directory  # noqa: E402


def test_ament_index_finds_package_and_executables():
    prefix = get_package_prefix("mpa_planner")
    assert os.path.isfile(os.path.join(prefix, "share", "ament_index", "resource_index", "packages", "mpa_planner"))
    for exe in ("planner_node", "demo"):
        path = os.path.join(prefix, "lib", "mpa_planner", exe)
        assert os.path.isfile(path) and os.access(path, os.X_OK), path


def test_share_holds_manifest_params_and_launch():
    share = get_package_share_directory("mpa_planner")
    for rel in ("package.xml", "config/params.yaml", "launch/planner.launch.py"):
        assert os.path.isfile(os.path.join(share, rel)), rel
    assert os.path.isdir(get_package_share_directory("mpa_planner_msgs"))


def test_params_yaml_matches_declared_parameters():
    from mpa_planner.planner_node import PARAMETERS
    text = open(os.path.join(get_package_share_directory("mpa_planner"), "config", "params.yaml")).read()
    for name in PARAMETERS:
        assert f"    {name}:" in text, name
