"""The package is installed where `ros2 run` and `ros2 launch` look for it."""

import os

from ros_harness import require_ros

require_ros()

from ament_index_python.packages import get_package_prefix  # noqa: E402
from ament_index_python.packages import get_package_share_directory  # noqa: E402


def test_ament_index_finds_package_and_executables():
    prefix = get_package_prefix("mpa_planner")
    assert os.path.isfile(
        os.path.join(prefix, "share", "ament_index", "resource_index", "packages", "mpa_planner")
    )
    for exe in ("planner_node", "lifecycle_planner_node", "mpa_planner_demo", "mpa-planner"):
        path = os.path.join(prefix, "lib", "mpa_planner", exe)
        assert os.path.isfile(path) and os.access(path, os.X_OK), path


def test_the_node_scripts_say_in_one_line_when_ros_is_missing(tmp_path):
    import subprocess
    import sys

    # a Python without ROS on its path: the entry points' own check answers
    code = ("import sys; sys.modules['rclpy'] = None; "
            "from mpa_planner.entry_points import planner_node; planner_node()")
    env = {k: v for k, v in os.environ.items()}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       cwd=str(tmp_path))
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.count("\n") == 1 and "needs ROS 2 Jazzy" in p.stderr, p.stderr


def test_share_holds_manifest_params_and_launch():
    share = get_package_share_directory("mpa_planner")
    for rel in ("package.xml", "config/params.yaml", "launch/planner.launch.py"):
        assert os.path.isfile(os.path.join(share, rel)), rel
    assert os.path.isdir(get_package_share_directory("mpa_planner_msgs"))


def test_params_yaml_matches_declared_parameters():
    from mpa_planner.app.parameters import PARAMETERS

    text = open(
        os.path.join(get_package_share_directory("mpa_planner"), "config", "params.yaml")
    ).read()
    for name in PARAMETERS:
        assert f"    {name}:" in text, name


def test_conversions_accept_every_robot_pose_type_and_reject_bad_frames():
    import math

    from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
    from nav_msgs.msg import Odometry

    from mpa_planner.ros import conversions as conv

    for cls in (Odometry, PoseStamped, PoseWithCovarianceStamped):
        m = cls()
        m.header.frame_id = "map"
        p = m.pose.pose if hasattr(m.pose, "covariance") else m.pose
        p.position.x, p.position.y = 1.5, -2.0
        p.orientation.z, p.orientation.w = math.sin(0.3), math.cos(0.3)
        x, y, yaw = conv.pose_from_msg("robot_pose", m, "map")
        assert (x, y) == (1.5, -2.0) and abs(yaw - 0.6) < 1e-12
        m.header.frame_id = "odom"
        try:
            conv.pose_from_msg("robot_pose", m, "map")
            raise AssertionError("frame mismatch not detected")
        except conv.InputError as e:
            assert e.code == conv.PlannerStatus.FRAME_MISMATCH and "'odom'" in str(e)


def test_the_command_line_is_on_path_after_sourcing_env_and_runs_with_ros2_run():
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = subprocess.run(
        ["bash", "-c", f"source {root}/.ci/env.sh && cd / && mpa-planner scenes"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0 and "1a" in out.stdout, out.stderr
    exe = os.path.join(get_package_prefix("mpa_planner"), "lib", "mpa_planner", "mpa-planner")
    assert os.access(exe, os.X_OK)  # where `ros2 run mpa_planner mpa-planner` looks
