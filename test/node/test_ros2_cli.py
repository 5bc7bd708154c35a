"""
The node as ROS users drive it: the real ``ros2`` command (run, launch, topic, service, ...).

The ``ros2`` command comes from a ROS install, or here from ``../shared/ros-extras`` (``make
setup`` builds it into ``.ros-extras/``); without it these tests skip and say so.
"""
import os
import re
import shutil
import subprocess
import tempfile
import time

import pytest
from ros_harness import Background, Client, latched_qos, require_ros, ros_env, run_until

require_ros()

from mpa_planner_msgs.msg import PlannerStatus  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402

ROS2 = shutil.which("ros2")
NO_ROS2 = "the ros2 command is not installed (make setup builds it from ../shared/ros-extras)"
pytestmark = pytest.mark.skipif(ROS2 is None, reason=NO_ROS2)
POSE = "geometry_msgs/msg/PoseStamped"
#: publish once, when the node's subscription matched, and keep the publisher a second so that the
#: message is delivered (the 0.1 s default of ros2cli loses it now and then under load)
PUB_ONCE = ("topic", "pub", "--once", "-w", "1", "--keep-alive", "1")
GOAL = "{header: {frame_id: map}, pose: {position: {x: 4.0, y: 6.0}, orientation: {w: 1.0}}}"
#: s, a node must exit within this after SIGINT
EXIT_WITHIN = 1.0


def ros2(*args, timeout=30.0):
    """Run ``ros2 ARGS`` to completion in the tests' DDS domain; return (returncode, output)."""
    p = subprocess.run([ROS2, *args], env=ros_env(), capture_output=True, text=True,
                       timeout=timeout)
    return p.returncode, p.stdout + p.stderr


def ros2_until(words, *args, tries=10):
    """Run ``ros2 ARGS`` until its output holds ``words`` (literally); return that output."""
    return run_until([ROS2, *args], re.escape(words), tries=tries)


def started(*args) -> Background:
    """Start a long-running ``ros2 run`` / ``ros2 launch`` in its own process group."""
    return Background([ROS2, *args])


@pytest.fixture(scope="module")
def client():
    c = Client("mpa_cli_client")
    c.paths, c.statuses = [], []
    c.node.create_subscription(Path, "plan", c.paths.append, latched_qos())
    c.node.create_subscription(PlannerStatus, "plan_status", c.statuses.append, 10)
    yield c
    c.close()
    ros2("daemon", "stop")


def test_ros2_run_topic_service_action_param_and_ctrl_c(client):
    node = started("run", "mpa_planner", "planner_node", "--ros-args", "-p", "scene:=1a")
    try:
        node.node_pid()
        rc, out = ros2(*PUB_ONCE, "/goal_pose", POSE, GOAL)
        assert rc == 0, out
        assert client.spin_until(lambda: client.paths, 20), "no path after ros2 topic pub"
        end = client.paths[-1].poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx((4.0, 6.0))

        # obstacles from `ros2 topic pub` (volatile): a circle on the straight line is then avoided
        obstacles = "{header: {frame_id: map}, circles: [{center: {x: 2.0, y: 3.0}, radius: 0.5}]}"
        rc, out = ros2(*PUB_ONCE, "/obstacles",
                       "mpa_planner_msgs/msg/ObstacleArray", obstacles)
        assert rc == 0, out
        start = GOAL.replace("x: 4.0, y: 6.0", "x: 0.0, y: 0.0")
        call = "{goal: " + GOAL + ", start: " + start + ", use_start: true}"
        rc, out = ros2("service", "call", "/plan_path", "mpa_planner_msgs/srv/PlanPath", call)
        assert rc == 0 and "success=True" in out, out
        pts = [tuple(map(float, p)) for p in _points(out)]
        assert pts and min(((x - 2.0) ** 2 + (y - 3.0) ** 2) ** 0.5 for x, y in pts) >= 0.5 - 1e-6

        rc, out = ros2("action", "send_goal", "/compute_path",
                       "mpa_planner_msgs/action/ComputePath", "{goal: " + GOAL + "}")
        assert rc == 0 and "SUCCEEDED" in out, out

        out = ros2_until("successful", "param", "set", "--no-daemon", "/planner_node", "penalty",
                         "50")
        assert "Set parameter successful" in out, out
        out = ros2_until("value is", "param", "get", "--no-daemon", "/planner_node", "penalty")
        assert "Double value is: 50.0" in out, out
        out = ros2_until("read-only", "param", "set", "--no-daemon", "/planner_node",
                         "robot_pose_topic", "x")
        assert "read-only" in out, out
    finally:
        took = node.interrupt()
    assert took < EXIT_WITHIN, f"planner_node took {took:.2f} s to exit after SIGINT"
    assert node.command_took < 2 * EXIT_WITHIN, f"the command took {node.command_took:.2f} s"
    assert "Traceback" not in node.output, node.output


def _points(service_output: str):
    """Return (x, y) of the poses in ``ros2 service call``'s printout of a PlanPath response."""
    point = r"position=geometry_msgs\.msg\.Point\(x=([-0-9.e]+), y=([-0-9.e]+)"
    return re.findall(point, service_output)


def test_ros2_launch_with_a_params_file_and_ctrl_c(client):
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        f.write("planner_node:\n  ros__parameters:\n"
                "    scene: '1b'\n    penalty: 20\n    num_agents: 12\n")
    try:
        node = started("launch", "mpa_planner", "planner.launch.py", f"params_file:={f.name}")
        try:
            node.node_pid()
            out = ros2_until("value is", "param", "get", "--no-daemon", "/planner_node",
                             "num_agents")
            assert "Integer value is: 12" in out, out
            out = ros2_until("value is", "param", "get", "--no-daemon", "/planner_node", "penalty")
            assert "Double value is: 20.0" in out, out
            n = len(client.statuses)
            far = GOAL.replace("x: 4.0, y: 6.0", "x: 8.0, y: 8.0")
            rc, out = ros2(*PUB_ONCE, "/goal_pose", POSE, far)
            assert client.spin_until(lambda: len(client.statuses) > n, 20), out
            assert client.statuses[-1].success, client.statuses[-1].error_msg
        finally:
            took = node.interrupt()
    finally:
        os.unlink(f.name)
    assert took < EXIT_WITHIN, f"planner_node took {took:.2f} s to exit after SIGINT"
    assert node.command_took < 2 * EXIT_WITHIN, f"the command took {node.command_took:.2f} s"
    assert "Traceback" not in node.output, node.output


def test_ros2_launch_takes_a_scene_and_refuses_a_missing_params_file(client):
    """Run the README's ``ros2 launch ... scene:=1a``: a goal_pose plans from 1a's start."""
    node = started("launch", "mpa_planner", "planner.launch.py", "scene:=1a")
    try:
        node.node_pid()
        out = ros2_until("value is", "param", "get", "--no-daemon", "/planner_node", "scene")
        assert "String value is: 1a" in out, out
        n = len(client.statuses)
        rc, out = ros2(*PUB_ONCE, "/goal_pose", POSE, GOAL)
        assert client.spin_until(lambda: len(client.statuses) > n, 20), out
        assert client.statuses[-1].success, client.statuses[-1].error_msg
    finally:
        took = node.interrupt()
    assert took < EXIT_WITHIN and "Traceback" not in node.output, node.output
    for launch_file in ("planner.launch.py", "nav2_planner.launch.py"):
        rc, out = ros2("launch", "mpa_planner", launch_file, "params_file:=/no/such.yaml")
        assert rc != 0 and "params_file:=/no/such.yaml: no such file" in out, out


def test_ros2_launch_beside_nav2_lifecycle_set_and_a_nav2_goal(client):
    """Run launch/nav2_planner.launch.py; ``ros2 lifecycle set`` brings it up (no manager here)."""
    try:
        from geometry_msgs.msg import TransformStamped
        from tf2_ros import StaticTransformBroadcaster
    except ImportError as e:
        pytest.skip(f"tf2_ros is not available ({e})")
    tf = StaticTransformBroadcaster(client.node)
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = "map", "base_link"
    t.header.stamp = client.node.get_clock().now().to_msg()
    t.transform.translation.x, t.transform.rotation.w = 1.0, 1.0
    tf.sendTransform(t)
    node = started("launch", "mpa_planner", "nav2_planner.launch.py")
    try:
        node.node_pid()
        out = ros2_until("unconfigured", "lifecycle", "get", "--no-daemon", "/mpa/planner_server",
                         tries=10)
        assert "unconfigured" in out, out
        for transition in ("configure", "activate"):
            for _ in range(10):  # a fresh --no-daemon process may not have discovered it yet
                rc, out = ros2("lifecycle", "set", "--no-daemon", "/mpa/planner_server",
                               transition)
                if "Node not found" not in out:
                    break
                time.sleep(0.5)
            assert rc == 0 and "Transitioning successful" in out, out
        out = ros2_until("active [3]", "lifecycle", "get", "--no-daemon", "/mpa/planner_server",
                         tries=10)
        assert "active [3]" in out, out
        client.spin_for(0.5)
        goal = ("{goal: {header: {frame_id: map}, pose: {position: {x: 4.0, y: 6.0}, "
                "orientation: {w: 1.0}}}, planner_id: GridBased, use_start: false}")
        rc, out = ros2("action", "send_goal", "/mpa/compute_path_to_pose",
                       "nav2_msgs/action/ComputePathToPose", goal, timeout=60)
        assert "Goal finished with status: SUCCEEDED" in out and "error_code: 0" in out, out
    finally:
        took = node.interrupt()
    assert took < EXIT_WITHIN, f"lifecycle_planner_node took {took:.2f} s to exit after SIGINT"
    assert "Traceback" not in node.output, node.output
