"""
``make demo``: start planner_node as ``ros2 run`` would, send it a goal, print the Path it returns.

The node plans on the built-in scene it is started with (``-p scene:=1a``: the paper's
scene 1a, start (0, 0));
this process is a separate ROS node that publishes ``goal_pose`` and listens
on ``plan`` and ``plan_status``. Then the node is stopped with SIGINT.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from mpa_planner_msgs.msg import PlannerStatus
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def node_executable(package: str = "mpa_planner", executable: str = "planner_node") -> str:
    """``<prefix>/lib/<package>/<executable>``, found through the ament index like ``ros2 run``."""
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix(package), "lib", package, executable)


def start_node(ros_args=(), env=None) -> subprocess.Popen:
    """Start the installed planner_node in its own process group (signalled like a terminal)."""
    cmd = [node_executable(), "--ros-args", *ros_args]
    return subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goal", type=float, nargs=2, default=(4.0, 6.0), metavar=("X", "Y"))
    ap.add_argument(
        "--timeout", type=float, default=20.0, help="s to wait for the node and the path"
    )
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    node_proc = start_node(("-p", "scene:=1a"))
    print(
        f"demo: started {node_executable()} (pid {node_proc.pid}) on the built-in scene 1a "
        "(scene:=1a)"
    )
    rclpy.init()
    client = Node("mpa_planner_demo")
    try:
        got, latency = _ask(client, args.goal, time.monotonic() + args.timeout)
        return _report(got, latency)
    finally:
        client.destroy_node()
        rclpy.try_shutdown()
        _stop(node_proc)


def _ask(client, goal_xy, deadline):
    """Publish ``goal_pose`` once the node listens; return ``(what came back, s to status)``."""
    got = {}
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    client.create_subscription(Path, "plan", lambda m: got.__setitem__("path", m), latched)
    client.create_subscription(
        PlannerStatus, "plan_status", lambda m: got.__setitem__("status", m), 10
    )
    pub = client.create_publisher(PoseStamped, "goal_pose", 10)
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(client, timeout_sec=0.1)
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.header.stamp = client.get_clock().now().to_msg()
    goal.pose.position.x, goal.pose.position.y = goal_xy
    goal.pose.orientation.w = 1.0
    t0 = time.monotonic()
    pub.publish(goal)
    print(f"demo: published goal_pose ({goal_xy[0]}, {goal_xy[1]}) in frame 'map'")
    while "status" not in got and time.monotonic() < deadline:
        rclpy.spin_once(client, timeout_sec=0.05)
    latency = time.monotonic() - t0
    while (
        "status" in got
        and got["status"].success
        and "path" not in got
        and time.monotonic() < deadline
    ):
        rclpy.spin_once(client, timeout_sec=0.05)
    return got, latency


def _report(got, latency) -> int:
    """Print the path and status received; return the exit code (0: a path)."""
    st, path = got.get("status"), got.get("path")
    if st is None:
        print("demo: no plan_status received", file=sys.stderr)
    elif not st.success:
        print(f"demo: planning failed: code {st.error_code}: {st.error_msg}", file=sys.stderr)
    elif path is not None:
        p = [(q.pose.position.x, q.pose.position.y) for q in path.poses]
        poly = sum(math.dist(a, b) for a, b in zip(p[:-1], p[1:]))
        print(
            f"demo: received nav_msgs/Path in frame '{path.header.frame_id}': {len(p)} poses "
            f"from ({p[0][0]:.3f}, {p[0][1]:.3f}) to ({p[-1][0]:.3f}, {p[-1][1]:.3f})"
        )
        print(
            f"demo: {st.algorithm}: length {st.length:.6f} m (polyline of the poses "
            f"{poly:.6f} m), "
            f"certified clearance {st.min_clearance:.6f} m, {st.evaluations} evaluations, "
            f"plan {1000 * st.planning_time:.1f} ms, goal-to-path {1000 * latency:.1f} ms"
        )
        return 0
    return 1


def _stop(node_proc) -> None:
    """Ctrl-C the node's process group; print its log and exit code."""
    os.killpg(node_proc.pid, signal.SIGINT)
    try:
        out, _ = node_proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(node_proc.pid, signal.SIGKILL)
        out, _ = node_proc.communicate()
    print("demo: node log:\n  " + "\n  ".join(out.strip().splitlines()))
    print(f"demo: node exited with {node_proc.returncode}")


if __name__ == "__main__":
    sys.exit(main())
