#!/usr/bin/env python3
"""
Nav2 goal acceptance: how long a ComputePathToPose goal waits for "accepted" while plans run.

Nav2's behaviour tree gives a server ``default_server_timeout`` (20 ms by default) to answer a
goal. This starts the installed planner_node, publishes a Nav2-like costmap of turtlebot3_world
(``../shared/maps``; a synthetic room map without it) latched and map -> base_link on TF, then
sends goals as the tree's ComputePathToPose node does (``planner_id`` GridBased, ``use_start``
false), each one ``--period`` s after the last, so that most arrive while the last one is being
planned (and preempt it). Prints the p50 / p99 / max time from sending a goal to its acceptance,
and how the goals ended. Needs the build with ``../shared/ros-extras``: ``source .ci/env.sh``;
without nav2_msgs or tf2_ros it says so in one line and exits 0.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time

os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped, TransformStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from scipy import ndimage  # noqa: E402

from mpa_planner.core import load_map_file  # noqa: E402
from mpa_planner.core.synthetic_maps import rooms  # noqa: E402
from mpa_planner.ros.demo import start_node  # noqa: E402

try:
    from nav2_msgs.action import ComputePathToPose
    from tf2_ros import StaticTransformBroadcaster
    MISSING = ""
except ImportError as e:  # (said in one line by main, which then exits 0, as the other benchmarks)
    MISSING = str(e)

MAP = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "maps",
                   "turtlebot3_world.yaml")
#: Nav2's defaults for a small robot: inscribed radius, inflation radius (m), cost scaling (1/m)
INSCRIBED, INFLATION, SCALING = 0.15, 0.55, 3.0


def nav2_costmap(occupied: np.ndarray, unknown: np.ndarray, res: float) -> np.ndarray:
    """Return the OccupancyGrid values Nav2's costmap publishes (100 lethal, 99 inscribed...)."""
    d = ndimage.distance_transform_edt(~occupied) * res
    cost = 252.0 * np.exp(-SCALING * np.maximum(d - INSCRIBED, 0.0))  # the inflation layer
    grid = np.where(d <= INSCRIBED, 99, np.rint(1 + 97 * (cost - 1) / 251)).astype(np.int8)
    grid[d > INFLATION] = 0
    grid[occupied] = 100
    grid[unknown] = -1
    return grid


def load() -> tuple[np.ndarray, float, tuple, str]:
    if os.path.exists(MAP):
        data, res, origin = load_map_file(MAP)
        name = "turtlebot3_world"
    else:
        data, res, origin, name = rooms(0, n_rooms=16), 0.05, (0.0, 0.0), "rooms (synthetic)"
    values = nav2_costmap(data >= 65, data < 0, res)
    return values, res, tuple(origin[:2]), name


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--goals", type=int, default=200)
    ap.add_argument("--period", type=float, default=0.05, help="s between goals")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if MISSING:
        print(f"bench_nav2: needs nav2_msgs and tf2_ros ({MISSING}; make setup builds them from "
              "../shared/ros-extras); nothing to run")
        return 0
    values, res, origin, name = load()
    free_r, free_c = np.nonzero(values == 0)
    rng = np.random.default_rng(args.seed)
    pick = rng.integers(0, len(free_r), args.goals + 1)
    xy = np.column_stack([origin[0] + (free_c[pick] + 0.5) * res,
                          origin[1] + (free_r[pick] + 0.5) * res])
    proc = start_node(("-p", "scene:=''", "-p", "seed:=1"))
    rclpy.init()
    n = Node("mpa_planner_bench_nav2")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = n.create_publisher(OccupancyGrid, "global_costmap/costmap", latched)
    m = OccupancyGrid()
    m.header.frame_id = "map"
    m.info.resolution, m.info.height, m.info.width = res, *values.shape
    m.info.origin.position.x, m.info.origin.position.y = origin
    m.info.origin.orientation.w = 1.0
    m.data = values.ravel().tolist()
    pub.publish(m)
    tf = StaticTransformBroadcaster(n)
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = "map", "base_link"
    t.header.stamp = n.get_clock().now().to_msg()
    t.transform.translation.x, t.transform.translation.y = map(float, xy[-1])
    t.transform.rotation.w = 1.0
    tf.sendTransform(t)
    client = ActionClient(n, ComputePathToPose, "compute_path_to_pose")
    waits, ends = [], {}
    try:
        if not client.wait_for_server(timeout_sec=20):
            print("bench_nav2: no compute_path_to_pose server", file=sys.stderr)
            return 1
        end = time.monotonic() + 2.0  # the costmap and TF reach the node
        while time.monotonic() < end:
            rclpy.spin_once(n, timeout_sec=0.05)
        results = []
        for x, y in xy[:-1]:
            g = ComputePathToPose.Goal(planner_id="GridBased", use_start=False)
            g.goal = PoseStamped()
            g.goal.header.frame_id = "map"
            g.goal.pose.position.x, g.goal.pose.position.y = float(x), float(y)
            g.goal.pose.orientation.w = 1.0
            t0 = time.perf_counter()
            fut = client.send_goal_async(g)
            while not fut.done():
                rclpy.spin_once(n, timeout_sec=0.001)
            waits.append(time.perf_counter() - t0)
            if fut.result().accepted:
                results.append(fut.result().get_result_async())
            next_at = t0 + args.period
            while time.perf_counter() < next_at:
                rclpy.spin_once(n, timeout_sec=0.001)
        end = time.monotonic() + 30
        while not all(r.done() for r in results) and time.monotonic() < end:
            rclpy.spin_once(n, timeout_sec=0.05)
        for r in results:
            if r.done():
                key = {4: "succeeded", 5: "canceled", 6: "aborted"}.get(r.result().status, "?")
                if key == "aborted" and r.result().result.error_code == 0:
                    key = "preempted"
                ends[key] = ends.get(key, 0) + 1
    finally:
        n.destroy_node()
        rclpy.try_shutdown()
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(10)
    w = 1000 * np.array(waits)
    print(f"bench_nav2: {name} costmap {values.shape[1]}x{values.shape[0]} at {res} m, "
          f"{len(w)} ComputePathToPose goals {1000 * args.period:.0f} ms apart (seed "
          f"{args.seed})")
    print(f"  goal accepted after: p50 {np.percentile(w, 50):.2f} ms, p99 "
          f"{np.percentile(w, 99):.2f} ms, max {w.max():.2f} ms")
    print(f"  goals ended: {', '.join(f'{v} {k}' for k, v in sorted(ends.items()))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
