#!/usr/bin/env python3
"""
Nav2 soak: planner_node as Nav2's planner server under a behaviour tree's load, over DDS.

Three processes: the installed ``planner_node`` (named ``planner_server``, with
``config/nav2_params.yaml``), a costmap publisher (this script with ``--publish``) and this
client. The publisher sends a Nav2-like global costmap of a warehouse of our own
(``core.synthetic_maps.warehouse``, 1006 x 1674 cells at 3 cm; nav2_bringup's Jazzy inflation:
robot 0.22 m, inflation radius 0.70 m, cost scaling 3.0) about every ``--period`` s, with a 0.3 m
lethal square moving 0.2 m a cycle through free space. The client sends a ``ComputePathToPose``
goal every ``--period`` s between random cells of cost < 128 (``use_start`` true), as a
behaviour tree replans; a goal still planning is then preempted by the next. With
``--preempt-every K`` every K-th goal is followed 50 ms later by another, as when a tree's goal is
updated mid-plan, so that preemptions happen however fast the plans are.

It prints goals sent / answered / succeeded / preempted / failed by code, goal-to-result and
goal-acceptance percentiles, how late preempted goals were answered (from the newer goal's
acceptance), paths entering a lethal cell of the costmap of their cycle, the node's RSS (with its
planning processes') over time, and how the node exits on SIGINT (seconds, exit code,
traceback). With ``--in-process`` it then plans the goals that succeeded again in this
process, each on its cycle's costmap, as the node's session and worker plan them, and prints the
ratio of the goal-to-result p99 over DDS to theirs. ``--json FILE`` writes the figures (the CI
test reads them). Asserts nothing.

    python benchmarks/soak_nav2.py [--duration 600] [--period 1.0] [--seed 0] [--json FILE]
        [--warmup 60] [--preempt-every K] [--in-process] [--node-param NAME:=VALUE ...]

Needs the build and nav2_msgs (``make setup`` builds them from ../shared/ros-extras); without
nav2_msgs it says so in one line and exits 0.
"""

from __future__ import annotations

import argparse
import array
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy import ndimage

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

#: nav2_bringup's Jazzy global costmap: inflation layer and robot
ROBOT_RADIUS, INFLATION_RADIUS, COST_SCALING = 0.22, 0.70, 3.0
COSTMAP_TOPIC = "/global_costmap/costmap"
#: the moving obstacle: side (m) and step per cycle (m)
BOX_SIDE, BOX_STEP = 0.3, 0.2
#: the client's goals: cells of cost below this (Nav2's 0-252 scale), at least this far apart (m)
FREE_COST, MIN_SPAN = 128, 1.0
#: s the client waits for the last answers before it stops the node
DRAIN = 10.0
#: s after a goal that ``--preempt-every`` sends another (sooner than any plan on this map ends)
PREEMPT_AFTER = 0.05
#: s between two samples of the node's RSS (often enough that each window of the growth figure
#: holds moments between plans, when the plan's arrays are freed)
RSS_PERIOD = 0.1


# ----------------------------------------------------------------------------- the world
def warehouse():
    from mpa_planner.core import synthetic_maps as maps

    grid, res = maps.warehouse(seed=0)
    return grid >= 50, res


def nav2_costs(lethal: np.ndarray, res: float) -> np.ndarray:
    """Nav2's inflation (0-254) of ``lethal`` cells: 254 lethal, 253 inscribed, then decaying."""
    d = ndimage.distance_transform_edt(~lethal) * res  # cell centre to lethal cell centre
    cost = np.where(d <= INFLATION_RADIUS,
                    np.floor(252.0 * np.exp(-COST_SCALING * (d - ROBOT_RADIUS))), 0.0)
    cost = np.where(d <= ROBOT_RADIUS, 253, np.minimum(cost, 252)).astype(np.int16)
    cost[lethal] = 254
    return cost


def occupancy_values(cost: np.ndarray) -> np.ndarray:
    """Nav2's translation of costs 0-254 to nav_msgs/OccupancyGrid values (0-100)."""
    out = np.rint(1.0 + 97.0 * (cost.astype(float) - 1.0) / 251.0).astype(np.int8)
    out[cost == 0] = 0
    out[cost == 253] = 99
    out[cost == 254] = 100
    return out


def with_box(base: np.ndarray, occ: np.ndarray, res: float, at, side: int) -> np.ndarray:
    """
    Return the OccupancyGrid values of the map with a lethal box of ``side`` cells at ``at``.

    As Nav2's inflation layer updates only the bounds of what changed: the costs are
    non-increasing in the distance to the nearest lethal cell, so with the box they are the
    larger of the map's own (``base``, :func:`nav2_costs` of ``occ``) and the box's alone,
    which reach INFLATION_RADIUS around it; the same values as :func:`nav2_costs` of the
    whole map with the box, in a small part of its time.
    """
    k = int(np.ceil(INFLATION_RADIUS / res)) + 2
    r0, c0 = max(at[0] - k, 0), max(at[1] - k, 0)
    r1, c1 = min(at[0] + side + k, occ.shape[0]), min(at[1] + side + k, occ.shape[1])
    box = np.zeros((r1 - r0, c1 - c0), dtype=bool)
    box[at[0] - r0:at[0] - r0 + side, at[1] - c0:at[1] - c0 + side] = True
    cost = base.copy()
    cost[r0:r1, c0:c1] = np.maximum(cost[r0:r1, c0:c1], nav2_costs(box, res))
    return occupancy_values(cost)


def publish(period: float, seed: int) -> None:
    """Publish a costmap every ``period`` s with the moving square in it (the publisher)."""
    import rclpy
    from nav_msgs.msg import OccupancyGrid
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    occ, res = warehouse()
    rng = np.random.default_rng(seed + 1)
    side, step = int(round(BOX_SIDE / res)), max(1, int(round(BOX_STEP / res)))
    # where the whole box fits free (its lower-left cell), by a box sum
    fits = ndimage.uniform_filter(occ.astype(float), size=side, origin=-(side // 2)) < 1e-9
    fits[-side:, :] = False
    fits[:, -side:] = False
    spots = np.argwhere(fits)
    base = nav2_costs(occ, res)  # the map's own inflation, once (the box's is added near it)
    rclpy.init(args=sys.argv[:1])  # (this script's own arguments are not ROS arguments)
    node = rclpy.create_node("soak_costmap_publisher")
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(OccupancyGrid, COSTMAP_TOPIC, qos)
    msg = OccupancyGrid()
    msg.header.frame_id = "map"
    msg.info.resolution = res
    msg.info.height, msg.info.width = occ.shape
    msg.info.origin.orientation.w = 1.0
    at, heading = spots[rng.integers(len(spots))], rng.integers(4)
    moves = np.array([(0, 1), (1, 0), (0, -1), (-1, 0)]) * step
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    next_t = time.monotonic()
    while not stop:
        nxt = at + moves[heading]
        if not (0 <= nxt[0] < occ.shape[0] and 0 <= nxt[1] < occ.shape[1] and fits[tuple(nxt)]):
            heading = rng.integers(4)  # blocked: turn (or jump when boxed in)
            if rng.random() < 0.1:
                at = spots[rng.integers(len(spots))]
        else:
            at = nxt
        values = with_box(base, occ, res, at, side)
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.data = array.array("b", values.tobytes())
        pub.publish(msg)
        next_t += period
        while not stop and time.monotonic() < next_t:
            rclpy.spin_once(node, timeout_sec=min(0.05, max(0.0, next_t - time.monotonic())))
    node.destroy_node()
    rclpy.try_shutdown()


# ------------------------------------------------------------------------------ the run
def _own_rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _children(pid: int) -> list:
    try:
        with open(f"/proc/{pid}/task/{pid}/children", encoding="ascii") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


def rss_mb(pid: int) -> float:
    """RSS (MB) of the node and its planning processes (its children)."""
    total = _own_rss_mb(pid)
    for child in _children(pid):
        child_mb = _own_rss_mb(child)
        if child_mb == child_mb:  # (not nan: it may have ended)
            total += child_mb
    return total


def pct(values, q):
    return float(np.percentile(values, q)) if len(values) else float("nan")


def start_node(log, extra=()):
    from ament_index_python.packages import get_package_prefix

    exe = os.path.join(get_package_prefix("mpa_planner"), "lib", "mpa_planner", "planner_node")
    params = os.path.join(ROOT, "config", "nav2_params.yaml")
    more = [a for p in extra for a in ("-p", p)]
    return subprocess.Popen(
        [exe, "--ros-args", "-r", "__node:=planner_server", "--params-file", params, *more],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True, env=dict(os.environ))


def run(args) -> dict:
    import rclpy
    from nav2_msgs.action import ComputePathToPose
    from nav_msgs.msg import OccupancyGrid
    from rclpy.action import ActionClient
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    log = tempfile.NamedTemporaryFile("w+", suffix=".log", delete=False)
    node_proc = start_node(log, args.node_param)
    publisher = subprocess.Popen(
        [sys.executable, os.path.abspath(__file__), "--publish", "--period", str(args.period),
         "--seed", str(args.seed)], start_new_session=True, env=dict(os.environ))
    rclpy.init(args=sys.argv[:1])  # (this script's own arguments are not ROS arguments)
    client = rclpy.create_node("soak_client")
    latest = {}  # the costmap the client saw last: values (H, W), resolution

    def on_costmap(msg):
        v = np.frombuffer(bytes(msg.data), dtype=np.int8).reshape(msg.info.height, msg.info.width)
        latest.update(values=v, res=msg.info.resolution, stamp=time.monotonic())

    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client.create_subscription(OccupancyGrid, COSTMAP_TOPIC, on_costmap, qos)
    action = ActionClient(client, ComputePathToPose, "compute_path_to_pose")
    t_ready = time.monotonic()
    while not (action.server_is_ready() and latest) and time.monotonic() - t_ready < 60:
        rclpy.spin_once(client, timeout_sec=0.05)
    if not (action.server_is_ready() and latest):
        raise SystemExit("soak: the node's action or the costmap never came up")
    # the node takes its first costmap (its log says so; preparing it takes seconds on a loaded
    # machine, and a goal sent before would wait for it: Nav2's costmap_update_timeout)
    while "it replaces the map" not in open(log.name, encoding="utf-8").read():
        if time.monotonic() - t_ready > 60:
            raise SystemExit("soak: the node never took the costmap")
        rclpy.spin_once(client, timeout_sec=0.05)
    rng = np.random.default_rng(args.seed)
    goals, rss = [], []
    base = map_res = None  # the bare map's values and cell size, for the replay
    if args.in_process:
        occ, map_res = warehouse()
        base = occupancy_values(nav2_costs(occ, map_res))
    t0 = time.monotonic()
    next_goal = next_rss = t0

    def send():
        v, res = latest["values"], latest["res"]
        ok = np.argwhere((v >= 0) & (v < 1 + 97 * (FREE_COST - 1) / 251))
        while True:
            a, b = ok[rng.integers(len(ok), size=2)]
            if np.hypot(*(a - b)) * res >= MIN_SPAN:
                break
        g = dict(id=len(goals), sent=time.monotonic(), accepted=None, answered=None,
                 status=None, code=None, message="", poses=0, lethal_hits=None, values=v,
                 res=res, ends=[[float((c[1] + 0.5) * res), float((c[0] + 0.5) * res)]
                                for c in (a, b)])
        if base is not None:  # (for the replay: the cells its costmap has that the bare map's
            changed = np.flatnonzero(v.ravel() != base.ravel())  # has not, a few thousand)
            g["changed"] = (changed, v.ravel()[changed])
        req = ComputePathToPose.Goal()
        for pose, cell in ((req.start, a), (req.goal, b)):
            pose.header.frame_id = "map"
            pose.pose.position.x = (cell[1] + 0.5) * res
            pose.pose.position.y = (cell[0] + 0.5) * res
            pose.pose.orientation.w = 1.0
        req.use_start = True
        future = action.send_goal_async(req)

        def accepted(f, g=g):
            handle = f.result()
            g["accepted"] = time.monotonic()
            if not handle.accepted:
                g["status"], g["answered"] = "REJECTED", g["accepted"]
                return
            handle.get_result_async().add_done_callback(lambda r, g=g: result(r, g))

        future.add_done_callback(accepted)
        goals.append(g)

    def result(f, g):
        g["answered"] = time.monotonic()
        r = f.result()
        g["status"] = {4: "SUCCEEDED", 5: "CANCELED", 6: "ABORTED"}.get(r.status, str(r.status))
        g["code"] = int(r.result.error_code)
        g["message"] = str(getattr(r.result, "error_msg", ""))
        pts = np.array([(p.pose.position.x, p.pose.position.y) for p in r.result.path.poses])
        g["poses"] = len(pts)
        if len(pts):
            g["lethal_hits"] = lethal_hits(pts, g.pop("values"), g.pop("res"))

    regular, extra_at = 0, None
    while time.monotonic() - t0 < args.duration:
        now = time.monotonic()
        if now >= next_goal:
            send()
            regular += 1
            if args.preempt_every and regular % args.preempt_every == 0:
                extra_at = now + PREEMPT_AFTER
            next_goal += args.period
        if extra_at is not None and now >= extra_at:
            send()  # a goal updated while the last one plans: it preempts that plan
            extra_at = None
        if now >= next_rss:
            rss.append((now - t0, rss_mb(node_proc.pid)))
            next_rss += RSS_PERIOD
        rclpy.spin_once(client, timeout_sec=0.005)
    t_drain = time.monotonic()
    while any(g["answered"] is None for g in goals) and time.monotonic() - t_drain < DRAIN:
        rclpy.spin_once(client, timeout_sec=0.02)
    rss.append((time.monotonic() - t0, rss_mb(node_proc.pid)))
    # the stop: SIGINT while costmaps still arrive and a last goal plans
    send()
    spin_until = time.monotonic() + 0.3
    while time.monotonic() < spin_until:
        rclpy.spin_once(client, timeout_sec=0.01)
    t_int = time.monotonic()
    os.killpg(node_proc.pid, signal.SIGINT)
    try:
        rc = node_proc.wait(timeout=10.0)
    except subprocess.TimeoutExpired:
        os.killpg(node_proc.pid, signal.SIGKILL)
        rc = node_proc.wait()
    exit_s = time.monotonic() - t_int
    goals.pop()  # (the goal sent at the stop is not counted)
    publisher.send_signal(signal.SIGTERM)
    try:
        publisher.wait(timeout=5)
    except subprocess.TimeoutExpired:
        publisher.kill()
    action.destroy()
    client.destroy_node()
    rclpy.try_shutdown()
    log.seek(0)
    output = log.read()
    log.close()
    os.unlink(log.name)
    reference = replay(goals, base, map_res, args) if base is not None else None
    return summarise(goals, rss, exit_s, rc, output, args, reference)


def replay(goals, base, res: float, args) -> list:
    """
    Plan the goals that succeeded again in this process, as the node's session and worker plan.

    Each on its own cycle's costmap (the bare map's with the cells that differed), taken as the
    node's input thread takes it; returns ``(goal id, s)`` of each plan alone: the in-process
    figure the goal-to-result latency over DDS is set against.
    """
    from bench_nav2_peers import node_settings, plan_as_node

    from mpa_planner.app.costmap import Costmap
    from mpa_planner.app.session import PlannerSession

    override = {}
    for item in args.node_param:  # NAME:=VALUE as ROS reads it: true/false, numbers, strings
        name, _, value = item.partition(":=")
        try:
            override[name] = json.loads(value)
        except ValueError:
            override[name] = value
    settings = node_settings(**override)
    session = PlannerSession()
    out = []
    for g in goals:
        if g["status"] != "SUCCEEDED" or "changed" not in g:
            continue
        idx, val = g["changed"]
        v = base.copy()
        v.ravel()[idx] = val
        session.use_costmap(Costmap(v, res, (0.0, 0.0), threshold=settings.cost_threshold,
                                    allow_unknown=settings.allow_unknown,
                                    previous=session.costmap), settings)
        _, dt, _ = plan_as_node(session, settings, *g["ends"])
        out.append((g["id"], dt))
    return out


def lethal_hits(pts, values, res) -> int:
    """Points of a path, every 1 cm along its segments, that lie in a lethal cell of ``values``."""
    seg = np.diff(pts, axis=0)
    longest = float(np.hypot(*seg.T).max()) if len(seg) else 0.0
    t = np.linspace(0.0, 1.0, max(1, int(np.ceil(longest / 0.01))) + 1)[:-1]  # (vectorised)
    dense = (pts[:-1, None, :] + t[None, :, None] * seg[:, None, :]).reshape(-1, 2)
    dense = np.vstack([dense, pts[-1:]])
    i = np.clip((dense[:, 1] / res).astype(int), 0, values.shape[0] - 1)
    j = np.clip((dense[:, 0] / res).astype(int), 0, values.shape[1] - 1)
    return int(np.count_nonzero(values[i, j] >= 100))


def summarise(goals, rss, exit_s, rc, output, args, reference=None) -> dict:
    answered = [g for g in goals if g["answered"] is not None]
    lat = [1e3 * (g["answered"] - g["sent"]) for g in answered]
    acc = [1e3 * (g["accepted"] - g["sent"]) for g in goals if g["accepted"] is not None]
    by = {}
    for g in answered:
        key = g["status"] if g["status"] != "ABORTED" else f"ABORTED({g['code']})"
        by[key] = by.get(key, 0) + 1
    # the core's plan time of each certified plan as the node logs it ("plan N (source): ...,
    # X ms"): what the goal-to-result latency adds to it is the node's and DDS's own
    planned = [float(m) for m in re.findall(r"\]: plan \d+ \([^)]*\): length .* ([0-9.]+) ms$",
                                            output, flags=re.M)]
    # preempted: aborted with code 0 and no path while a newer goal had been accepted
    late = []
    for g, newer in zip(goals, goals[1:]):
        if g["status"] == "ABORTED" and g["code"] == 0 and newer["accepted"] is not None:
            late.append(1e3 * max(0.0, g["answered"] - newer["accepted"]))
    # growth: the median of the last quarter of the samples after the warm-up minus that of the
    # first quarter (a sample swings +-40 MB with the arrays a plan has in use; a leak moves the
    # median)
    warmup = min(args.warmup, args.duration / 2)
    after = [m for t, m in rss if t >= warmup]
    k = max(1, len(after) // 4)
    growth = float(np.median(after[-k:]) - np.median(after[:k])) if after else float("nan")
    # ... and of the floors (the least RSS of each quarter): what stays allocated between plans,
    # which a leak raises and the arrays of the plans in flight do not
    floor = float(min(after[-k:]) - min(after[:k])) if after else float("nan")
    return dict(
        duration=args.duration, period=args.period, seed=args.seed,
        preempt_every=args.preempt_every,
        sent=len(goals), answered=len(answered),
        unanswered=[g["id"] for g in goals if g["answered"] is None],
        succeeded=by.get("SUCCEEDED", 0), preempted=len(late), outcomes=by,
        latency_ms=dict(p50=pct(lat, 50), p99=pct(lat, 99), max=max(lat, default=float("nan"))),
        succeeded_latency_ms=dict(
            p50=pct([1e3 * (g["answered"] - g["sent"]) for g in answered
                     if g["status"] == "SUCCEEDED"], 50),
            p99=pct([1e3 * (g["answered"] - g["sent"]) for g in answered
                     if g["status"] == "SUCCEEDED"], 99)),
        acceptance_ms=dict(p50=pct(acc, 50), p99=pct(acc, 99), max=max(acc, default=float("nan"))),
        node_plan_ms=dict(p50=pct(planned, 50), p99=pct(planned, 99)),
        in_process_ms=None if reference is None else dict(
            plans=len(reference), p50=pct([1e3 * t for _, t in reference], 50),
            p99=pct([1e3 * t for _, t in reference], 99)),
        slowest_acceptances=[  # (goal, s from the first goal, ms): where the tail came from
            (g["id"], round(g["sent"] - goals[0]["sent"], 1),
             round(1e3 * (g["accepted"] - g["sent"]), 1))
            for g in sorted((g for g in goals if g["accepted"] is not None),
                            key=lambda g: g["sent"] - g["accepted"])[:5]],
        acceptances_over_ms={limit: sum(1 for a in acc if a > limit) for limit in (20, 50, 100)},
        preempted_answer_ms=dict(p50=pct(late, 50), p99=pct(late, 99),
                                 max=max(late, default=float("nan"))),
        lethal_paths=sum(1 for g in answered if g.get("lethal_hits")),
        rss_mb=[(round(t, 1), round(m, 1)) for t, m in rss],
        rss_growth_after_warmup_mb=growth, rss_floor_growth_after_warmup_mb=floor,
        warmup_s=warmup,
        exit_s=exit_s, exit_code=rc, traceback="Traceback" in output,
        node_log_tail=output.splitlines()[-5:],
        failures=[dict(id=g["id"], code=g["code"], message=g["message"], start=g["ends"][0],
                       goal=g["ends"][1]) for g in answered
                  if g["status"] == "ABORTED" and g["code"] != 0],
    )


def report(r: dict) -> None:
    print(f"soak: {r['duration']:g} s, a goal every {r['period']:g} s, seed {r['seed']}"
          + (f", every {r['preempt_every']}th followed {1e3 * PREEMPT_AFTER:g} ms later by another"
             if r.get("preempt_every") else ""))
    print(f"  goals sent {r['sent']}, answered {r['answered']}, succeeded {r['succeeded']}, "
          f"preempted {r['preempted']}; outcomes {r['outcomes']}; never answered "
          f"{r['unanswered'] or 'none'}")
    for name in ("latency_ms", "succeeded_latency_ms", "acceptance_ms", "preempted_answer_ms"):
        v = r[name]
        print(f"  {name:22s} " + ", ".join(f"{k} {x:.1f}" for k, x in v.items()))
    v = r["node_plan_ms"]
    print(f"  node_plan_ms           p50 {v['p50']:.1f}, p99 {v['p99']:.1f} (the core's plan time "
          "of each certified plan, from the node's log)")
    if r.get("in_process_ms"):
        v = r["in_process_ms"]
        print(f"  the {v['plans']} succeeded goals planned again in-process (session and worker, "
              f"each on its cycle's costmap): p50 {v['p50']:.1f}, p99 {v['p99']:.1f} ms; "
              f"succeeded goal-to-result p99 / in-process p99 "
              f"{r['succeeded_latency_ms']['p99'] / v['p99']:.2f}")
    print("  slowest acceptances (goal, s from the first goal, ms): "
          + ", ".join(f"({i}, {t:g}, {ms:g})" for i, t, ms in r["slowest_acceptances"])
          + "; acceptances over 20 / 50 / 100 ms: "
          + " / ".join(str(n) for n in r["acceptances_over_ms"].values()))
    for f in r["failures"]:
        print(f"  goal {f['id']} failed, code {f['code']}: {f['message']} (start "
              f"{f['start'][0]:.3f}, {f['start'][1]:.3f}; goal {f['goal'][0]:.3f}, "
              f"{f['goal'][1]:.3f})")
    print(f"  paths entering a lethal cell of their cycle's costmap: {r['lethal_paths']}")
    pts = r["rss_mb"]
    marks, minute = [pts[0]], 60
    for p in pts:
        if p[0] >= minute:
            marks.append(p)
            minute = 60 * (int(p[0]) // 60 + 1)
    marks.append(pts[-1])
    print("  node RSS with its planning processes (s, MB): "
          + ", ".join(f"({t:g}, {m:g})" for t, m in marks))
    print(f"  RSS growth after the first {r['warmup_s']:g} s (median of the last quarter of the "
          f"samples minus the first's): {r['rss_growth_after_warmup_mb']:+.1f} MB; of their "
          f"floors (least RSS of each): {r['rss_floor_growth_after_warmup_mb']:+.1f} MB")
    print(f"  SIGINT: exited in {r['exit_s']:.2f} s, code {r['exit_code']}, "
          f"traceback {'yes' if r['traceback'] else 'no'}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=600.0, help="s of goals")
    ap.add_argument("--period", type=float, default=1.0, help="s between goals (and costmaps)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preempt-every", type=int, default=0, metavar="K",
                    help="after every K-th goal send another %g s later, which preempts its "
                         "plan (0: never)" % PREEMPT_AFTER)
    ap.add_argument("--json", default="", help="write the figures here")
    ap.add_argument("--in-process", action="store_true",
                    help="after the run, plan the goals that succeeded again in this process, "
                         "each on its cycle's costmap, and print the ratio of the latencies")
    ap.add_argument("--warmup", type=float, default=60.0,
                    help="s after which the RSS growth is measured (at most half the run)")
    ap.add_argument("--node-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="a parameter of the node besides config/nav2_params.yaml (repeatable)")
    ap.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.publish:
        publish(args.period, args.seed)
        return 0
    try:
        import nav2_msgs.action  # noqa: F401
    except ImportError:
        print("soak_nav2: nav2_msgs is not installed (make setup builds it from "
              "../shared/ros-extras); nothing to run")
        return 0
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    r = run(args)
    report(r)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(r, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
