#!/usr/bin/env python3
"""
Node latency: from publishing goal_pose to receiving the Path, beside the core's own plan time.

Starts the installed planner_node (default parameters, built-in scene 1a) in
its own process and DDS domain, sends goals from this process one at a time
and prints medians. Needs the build: ``make bench-node`` (or ``source .ci/env.sh``).
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import time

os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from mpa_planner_msgs.msg import PlannerStatus  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from mpa_planner.core import plan, scenes  # noqa: E402
from mpa_planner.ros.demo import start_node  # noqa: E402

GOALS = [(4.0, 6.0), (5.0, 5.0), (3.0, 7.0), (6.0, 4.0), (4.5, 6.5)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=25)
    args = ap.parse_args()
    proc = start_node(("-p", "scene:=1a"))
    rclpy.init()
    n = Node("mpa_planner_bench")
    got = {}
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    n.create_subscription(
        Path, "plan", lambda m: got.__setitem__("path", (time.perf_counter(), m)), latched
    )
    n.create_subscription(PlannerStatus, "plan_status", lambda m: got.__setitem__("status", m), 10)
    pub = n.create_publisher(PoseStamped, "goal_pose", 10)
    latency, plan_time = [], []
    try:
        t_end = time.monotonic() + 20
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            rclpy.spin_once(n, timeout_sec=0.1)
        for i in range(args.goals + 2):  # two warm-up goals
            got.clear()
            g = PoseStamped()
            g.header.frame_id = "map"
            g.pose.position.x, g.pose.position.y = GOALS[i % len(GOALS)]
            g.pose.orientation.w = 1.0
            t0 = time.perf_counter()
            pub.publish(g)
            deadline = time.monotonic() + 10
            while ("path" not in got or "status" not in got) and time.monotonic() < deadline:
                rclpy.spin_once(n, timeout_sec=0.005)
            if "path" not in got or not got["status"].success:
                print(f"goal {i}: no path ({got.get('status')})", file=sys.stderr)
                return 1
            if i >= 2:
                latency.append(got["path"][0] - t0)
                plan_time.append(got["status"].planning_time)
            time.sleep(0.05)
    finally:
        n.destroy_node()
        rclpy.try_shutdown()
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=10)
    overhead = [a - b for a, b in zip(latency, plan_time)]
    sc = scenes.get("1a")
    core = []
    for i in range(args.goals):
        t0 = time.perf_counter()
        plan(sc.with_endpoints(goal=GOALS[i % len(GOALS)]), seed=i)
        core.append(time.perf_counter() - t0)
    ms = lambda xs: 1000 * statistics.median(xs)  # noqa: E731
    print(f"## Node latency, default parameters, scene 1a, {len(latency)} goals\n")
    print("| quantity | median ms |")
    print("|---|---|")
    print(f"| goal_pose published -> Path received | {ms(latency):.1f} |")
    print(f"| plan time inside the node (PlannerStatus.planning_time) | {ms(plan_time):.1f} |")
    print(f"| node overhead (latency - plan time, per goal) | {ms(overhead):.1f} |")
    print(f"| core plan() in this process, same goals | {ms(core):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
