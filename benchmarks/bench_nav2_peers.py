#!/usr/bin/env python3
"""
mpa_planner beside Nav2's NavFn and Theta* on Nav2-like costmaps: safety, cost, length, curvature.

Costmaps (``../shared/nav2-peers/costmaps.py``, nav2_bringup's Jazzy values ``JAZZY_BRINGUP``) of
turtlebot3_world, depot (``../shared/maps``) and a warehouse of our own
(``core.synthetic_maps.warehouse``, 1006 x 1674 cells). ``--pairs`` seeded start/goal pairs per map
in cells of cost < 128, at least 1 m apart. mpa_planner plans as the node does: its parameter
defaults with ``config/nav2_params.yaml``, the costmap as the node receives it
(``nav_msgs/OccupancyGrid`` values), the session's request and the worker. NavFn and Theta* run
with their plugins' defaults on the same costmap, in the same run, on a fresh instance for every
pair (Theta*'s plugin frees the previous plan's start cell; see ``run_map``), their second, warm
call timed.

Every figure is measured here, not taken from a planner: the closest approach of each path's
segments to the lethal cells' squares (exact segment-to-square distances), the mean of c/252
sampled every half cell along the path, the length, and the max curvature of the path resampled
every 5 cm (Menger curvature of consecutive triples). Whether a disc of ``robot_radius`` can
travel between a pair is decided here too: a pair is *connected* when the 4-connected cells whose
centres keep ``robot_radius + res/2`` from every lethal square join them (a sufficient test: a
step between two such centres keeps the radius), and *disconnected* when even the 8-connected
cells whose centres keep ``robot_radius - res/sqrt(2)`` do not (a necessary one); the rest are
undecided (counted). Prints figures and the issue's targets with ratios; asserts nothing.

    python benchmarks/bench_nav2_peers.py [--pairs 30] [--only turtlebot3_world,depot]
        [--plots DIR] [--changing]

``--changing``: before each of our plans a new costmap (a small lethal box moved in the map's most
open spot), processed as the node's input thread processes it; its time is printed apart (the
plan's time is what a goal waits, the costmap having arrived before it).

Without ``../shared/nav2-peers`` (or g++) it says so in one line and exits 0.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
SHARED = os.path.join(ROOT, "..", "shared")
PEERS = os.path.join(SHARED, "nav2-peers")


def load_peers():
    """Return the modules (costmaps, nav2_peers), building the library when needed; or exit 0."""
    if not os.path.isdir(PEERS):
        print(f"bench_nav2_peers: {PEERS} is absent; nothing to compare with")
        sys.exit(0)
    lib = os.environ.get("NAV2_PEERS_LIB")
    if not lib or not os.path.exists(lib):
        out = os.path.join(tempfile.gettempdir(), "nav2-peers")
        lib = os.path.join(out, "libnav2peers.so")
        if not os.path.exists(lib):
            r = subprocess.run(["bash", os.path.join(PEERS, "build.sh"), out],
                               capture_output=True, text=True)
            if r.returncode != 0 or not os.path.exists(lib):
                print("bench_nav2_peers: could not build the Nav2 peers (g++?): "
                      + (r.stderr or r.stdout).strip().splitlines()[-1:][0]
                      if (r.stderr or r.stdout).strip() else "bench_nav2_peers: build failed")
                sys.exit(0)
        os.environ["NAV2_PEERS_LIB"] = lib
    sys.path.insert(0, PEERS)
    import costmaps
    import nav2_peers
    return costmaps, nav2_peers


# ----------------------------------------------------------------- exact measures (ours)
def segment_square_distance(a, b, lo, hi):
    """Exact distance between segments ``a``-``b`` ``(P, 2)`` and boxes ``[lo, hi]`` ``(P, 2)``."""
    d = b - a
    # the slab test: does the segment meet the box?
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - a) / d
        t2 = (hi - a) / d
    tmin = np.where(d == 0, np.where((a >= lo) & (a <= hi), -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(d == 0, np.where((a >= lo) & (a <= hi), np.inf, -np.inf), np.maximum(t1, t2))
    enter = np.maximum(np.max(tmin, axis=1), 0.0)
    leave = np.minimum(np.min(tmax, axis=1), 1.0)
    meets = enter <= leave

    def point_box(p):
        q = np.maximum(np.maximum(lo - p, p - hi), 0.0)
        return np.hypot(q[:, 0], q[:, 1])

    best = np.minimum(point_box(a), point_box(b))
    dd = np.maximum((d * d).sum(axis=1), 1e-300)
    for cx, cy in ((0, 0), (0, 1), (1, 0), (1, 1)):
        c = np.column_stack([np.where(cx, hi[:, 0], lo[:, 0]), np.where(cy, hi[:, 1], lo[:, 1])])
        t = np.clip(((c - a) * d).sum(axis=1) / dd, 0.0, 1.0)
        best = np.minimum(best, np.hypot(*(a + t[:, None] * d - c).T))
    return np.where(meets, 0.0, best)


class Lethal:
    """The lethal cells' squares of a costmap, with a k-d tree of their centres."""

    def __init__(self, cost, res, origin):
        rows, cols = np.nonzero(cost == 254)
        self.res, self.origin = res, origin
        self.lo = np.column_stack([origin[0] + cols * res, origin[1] + rows * res])
        self.tree = cKDTree(self.lo + 0.5 * res)

    def path_clearance(self, path, reach=1.0):
        """Exact least distance (m) of the polyline ``(K, 2)`` to the lethal squares (<= reach)."""
        a, b = path[:-1], path[1:]
        mid, half = 0.5 * (a + b), 0.5 * np.hypot(*(b - a).T)
        best = np.inf
        for i, near in enumerate(self.tree.query_ball_point(mid, half + reach + self.res)):
            if near:
                near = np.asarray(near)
                lo = self.lo[near]
                d = segment_square_distance(np.repeat(a[i:i + 1], len(near), 0),
                                            np.repeat(b[i:i + 1], len(near), 0), lo, lo + self.res)
                best = min(best, float(d.min()))
        return min(best, reach)

    def centre_clearance(self, shape):
        """``(H, W)`` exact distance of every cell centre to the lethal squares (capped at 3 m)."""
        h, w = shape
        res = self.res
        lethal = np.zeros(shape, bool)
        lethal[np.rint((self.lo[:, 1] - self.origin[1]) / res).astype(int),
               np.rint((self.lo[:, 0] - self.origin[0]) / res).astype(int)] = True
        # centre to the nearest lethal centre: within res/sqrt(2) of the distance to the squares
        dc = ndimage.distance_transform_edt(~lethal) * res
        out = np.minimum(dc, 3.0)
        band = np.flatnonzero((dc < 1.5).ravel())
        rr, cc = np.unravel_index(band, shape)
        p = np.column_stack([self.origin[0] + (cc + 0.5) * res, self.origin[1] + (rr + 0.5) * res])
        k = min(16, len(self.lo))
        _, idx = self.tree.query(p, k=k)
        idx = idx.reshape(len(p), k)
        q = np.maximum(np.maximum(self.lo[idx] - p[:, None], p[:, None] - self.lo[idx] - res), 0)
        exact = np.hypot(q[..., 0], q[..., 1]).min(axis=1)
        out.ravel()[band] = exact
        return out


class Connectivity:
    """Whether a disc of ``radius`` can travel between two cells (see the module docstring)."""

    def __init__(self, lethal, shape, radius):
        clr = lethal.centre_clearance(shape)
        res = lethal.res
        self.sure, _ = ndimage.label(clr >= radius + 0.5 * res)
        self.maybe, _ = ndimage.label(clr >= radius - res / np.sqrt(2.0),
                                      structure=np.ones((3, 3)))

    def __call__(self, start_cell, goal_cell):
        """Return ``"connected"``, ``"disconnected"`` or ``"undecided"``."""
        return connectivity(self.sure, self.maybe, start_cell, goal_cell)


def connectivity(sure, maybe, start_cell, goal_cell):
    """Return the verdict of the sufficient (``sure``) and necessary (``maybe``) labels."""
    (si, sj), (gi, gj) = start_cell, goal_cell
    if sure[si, sj] and sure[si, sj] == sure[gi, gj]:
        return "connected"
    if not maybe[si, sj] or maybe[si, sj] != maybe[gi, gj]:
        return "disconnected"
    return "undecided"


def resample(path, step):
    """Return the polyline ``(K, 2)`` resampled every ``step`` m along its length."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return path[:1]
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / step)) + 1))
    return np.column_stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])])


def max_curvature(path, step=0.05):
    """Max Menger curvature (1/m) of the path resampled every ``step`` m."""
    p = resample(path, step)
    if len(p) < 3:
        return 0.0
    a, b, c = p[:-2], p[1:-1], p[2:]
    ab, bc, ca = (np.hypot(*(b - a).T), np.hypot(*(c - b).T), np.hypot(*(a - c).T))
    area2 = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(ab * bc * ca > 0, 2.0 * area2 / (ab * bc * ca), 0.0)
    return float(k.max())


def mean_cost(path, cost, res, origin):
    """Mean of c/252 sampled every half cell along the path (unknown cells count 0)."""
    p = resample(path, 0.5 * res)
    j = np.clip(((p[:, 0] - origin[0]) / res).astype(int), 0, cost.shape[1] - 1)
    i = np.clip(((p[:, 1] - origin[1]) / res).astype(int), 0, cost.shape[0] - 1)
    c = cost[i, j].astype(float)
    c[c == 255] = 0.0
    return float(np.mean(c / 252.0))


# ----------------------------------------------------------------------- the runs
def node_settings(**override):
    """Return the node's defaults with config/nav2_params.yaml's planner_server values."""
    import yaml

    from mpa_planner.app.parameters import PARAMETERS, Settings

    with open(os.path.join(ROOT, "config", "nav2_params.yaml"), encoding="utf-8") as f:
        conf = yaml.safe_load(f)["/**/planner_server"]["ros__parameters"]
    values = {n: s.default for n, s in PARAMETERS.items()}
    values.update({k: v for k, v in conf.items() if k in values})
    values.update(override)
    return Settings.from_values(values)


def plan_as_node(session, settings, start, goal):
    """Plan through the node's session and worker; return ``(path or None, seconds, message)``."""
    from mpa_planner.app.status import Code, InputError
    from mpa_planner.app.worker import PlannerWorker

    t0 = time.perf_counter()
    try:
        req = session.request((goal[0], goal[1], None), settings, start=(start[0], start[1], None))
    except InputError as e:
        return None, time.perf_counter() - t0, str(e)
    worker = PlannerWorker(lambda r: None)
    worker.submit(req)
    req.done.wait()
    worker.stop()
    dt = time.perf_counter() - t0
    return (req.result.path if req.code == Code.NONE else None), dt, req.message


def warehouse_occ():
    from mpa_planner.core import synthetic_maps as maps

    grid, res = maps.warehouse(seed=0)  # 0 free, 100 occupied
    return np.where(grid >= 50, 100, 0).astype(np.int8), res, (0.0, 0.0)


def pick_pairs(cost, res, origin, n, rng):
    ok = np.argwhere(cost < 128)
    pairs = []
    while len(pairs) < n:
        a, b = ok[rng.integers(len(ok), size=2)]
        pa = (origin[0] + (a[1] + 0.5) * res, origin[1] + (a[0] + 0.5) * res)
        pb = (origin[0] + (b[1] + 0.5) * res, origin[1] + (b[0] + 0.5) * res)
        if np.hypot(pa[0] - pb[0], pa[1] - pb[1]) >= 1.0:
            pairs.append((pa, pb, tuple(a), tuple(b)))
    return pairs


def run_map(name, occ, res, origin, args, costmaps, nav2_peers):
    from mpa_planner.app.costmap import Costmap
    from mpa_planner.app.session import PlannerSession

    cost = costmaps.nav2_costmap(occ, res, **costmaps.JAZZY_BRINGUP)
    values = costmaps.occupancy_grid_values(cost)
    radius = costmaps.JAZZY_BRINGUP["robot_radius"]
    s = node_settings(**args.override)
    session = PlannerSession()
    t0 = time.perf_counter()
    first = Costmap(values, res, origin, threshold=s.cost_threshold, allow_unknown=s.allow_unknown)
    session.use_costmap(first, s)  # (prepared and taken as the node's input thread does)
    whole = time.perf_counter() - t0  # the first costmap: everything built whole
    # --changing: before every plan a new costmap, a 6-cell lethal box moved by a cell in the most
    # open spot of the map (as Nav2's obstacle layer changes it every cycle), taken as the node's
    # input thread takes it (a Costmap after the last one, prepared); its time is "input"
    room = ndimage.distance_transform_edt(cost < 253)  # cells from the inscribed zone
    yy, xx = np.mgrid[0:cost.shape[0], 0:cost.shape[1]]
    inputs = []

    def new_costmap(k, a, b):
        """Put the box in the most open spot at least 1.5 m from the pair's ends."""
        far = np.ones(cost.shape, bool)
        for px, py in (a, b):
            far &= np.hypot((xx + 0.5) * res + origin[0] - px,
                            (yy + 0.5) * res + origin[1] - py) >= 1.5
        spot = np.unravel_index(np.argmax(np.where(far, room, -1.0)), cost.shape)
        v = values.copy()
        r0, c0 = spot[0] - 3, spot[1] - 3 + (k % 2)
        v[r0:r0 + 6, c0:c0 + 6] = 100
        t0 = time.perf_counter()
        cm = Costmap(v, res, origin, threshold=s.cost_threshold, allow_unknown=s.allow_unknown,
                     previous=session.costmap)
        session.use_costmap(cm, s)
        inputs.append(time.perf_counter() - t0)
    lethal = Lethal(cost, res, origin)
    connected = Connectivity(lethal, cost.shape, radius)
    rng = np.random.default_rng(args.seed)
    rows = {k: [] for k in ("navfn", "theta", "mpa")}
    kinds = {"connected": 0, "disconnected": 0, "undecided": 0}
    failed_connected, too_close = [], {k: 0 for k in rows}
    plots = []
    for i, (a, b, ca, cb) in enumerate(pick_pairs(cost, res, origin, args.pairs, rng)):
        kind = connected(ca, cb)
        kinds[kind] += 1
        found = {}
        # A new pair of peers for every pair: the Theta* plugin's createPlan calls clearStart()
        # before setStartAndGoal(), so it frees the *previous* plan's start cell, which the
        # glue does not restore (it restores this plan's start); on one long-lived instance the
        # costmap gathers free cells at every earlier start (in Nav2 the layers rewrite them the
        # next cycle). A fresh instance clears only its default start, cell (0, 0), a map corner.
        # Each peer plans twice and the second, warm call is timed, as in a running planner
        # server.
        peers = nav2_peers.Peers(cost, res, origin)
        for planner in ("navfn", "theta", "mpa"):
            if planner == "mpa":
                if args.changing:
                    new_costmap(i, a, b)
                path, dt, msg = plan_as_node(session, s, a, b)
            else:
                getattr(peers, planner)(a, b)
                t0 = time.perf_counter()
                path, msg = getattr(peers, planner)(a, b)
                dt = time.perf_counter() - t0
            if path is None or len(path) < 2:
                if planner == "mpa" and kind == "connected":
                    failed_connected.append((i, msg))
                continue
            path = np.asarray(path, float)
            clr = lethal.path_clearance(path)
            too_close[planner] += clr < radius - 1e-9
            rows[planner].append(dict(length=float(np.hypot(*np.diff(path, axis=0).T).sum()),
                                      clearance=clr, cost=mean_cost(path, cost, res, origin),
                                      curvature=max_curvature(path), time=dt, pair=i))
            found[planner] = path
        if len(found) == 3:  # the picture: the longest pair that all three planned
            span = float(np.hypot(*np.subtract(a, b)))
            if not plots or span > plots[0][0]:
                plots[:] = [(span, found)]
    return dict(name=name, shape=cost.shape, rows=rows, kinds=kinds, too_close=too_close,
                failed=failed_connected, cost=cost, res=res, origin=origin, plots=plots,
                pairs=args.pairs, inputs=inputs, whole=whole)


def report(r):
    med = {p: {k: statistics.median(x[k] for x in rows) if rows else float("nan")
               for k in ("length", "clearance", "cost", "curvature", "time")}
           for p, rows in r["rows"].items()}
    mins = {p: min((x["clearance"] for x in rows), default=float("nan"))
            for p, rows in r["rows"].items()}
    h, w = r["shape"]
    k = r["kinds"]
    print(f"\n## {r['name']} ({w} x {h} cells at {r['res']} m), {r['pairs']} pairs: "
          f"{k['connected']} connected for the robot's disc, {k['disconnected']} not, "
          f"{k['undecided']} undecided")
    print("| planner | solved | length m | closest to lethal m (min) | mean cost c/252 "
          "| max curvature 1/m | time ms | closer than robot_radius |")
    print("|---|---|---|---|---|---|---|---|")
    names = {"navfn": "NavFn", "theta": "Theta*", "mpa": "mpa_planner"}
    for p in ("navfn", "theta", "mpa"):
        m = med[p]
        print(f"| {names[p]} | {len(r['rows'][p])}/{r['pairs']} | {m['length']:.2f} | "
              f"{m['clearance']:.3f} ({mins[p]:.3f}) | {m['cost']:.3f} | {m['curvature']:.1f} | "
              f"{1000 * m['time']:.0f} | {r['too_close'][p]} |")
    ours, th = med["mpa"], med["theta"]
    t = {p: [x["time"] for x in rows] for p, rows in r["rows"].items()}
    if t["mpa"]:
        q = {p: (1000 * float(np.median(v)), 1000 * float(np.percentile(v, 99)))
             for p, v in t.items() if v}
        print("time ms, median / p99: " + "; ".join(
            f"{names[p]} {a:.0f} / {b:.0f}" for p, (a, b) in q.items())
            + f"; ours / Theta*'s median {q['mpa'][0] / max(q['theta'][0], 1e-9):.0f}x"
            + (f"; input thread per changed costmap (convert, lattice, costs, routes) median "
               f"{1000 * float(np.median(r['inputs'])):.0f} ms, "
               f"{100 * float(np.median(r['inputs'])) / r['whole']:.0f} % of the first costmap's "
               f"whole build ({1000 * r['whole']:.0f} ms)" if r["inputs"] else ""))
    solved_connected = k["connected"] - len(r["failed"])
    print(f"targets: success on connected pairs {solved_connected}/{k['connected']}"
          f"{' (failed: ' + '; '.join(f'pair {i}: {m}' for i, m in r['failed']) + ')' if r['failed'] else ''}; "  # noqa: E501
          f"paths closer than robot_radius {r['too_close']['mpa']}; "
          f"mean cost / Theta*'s {ours['cost'] / th['cost']:.2f} (<= 1); "
          f"length / Theta*'s {ours['length'] / th['length']:.3f} (<= 1); "
          f"max curvature / Theta*'s {ours['curvature'] / th['curvature']:.2f} (<= 0.33); "
          f"closest approach / Theta*'s {ours['clearance'] / th['clearance']:.2f} (>= 1)")
    # the same ratios pair by pair (ours / Theta*'s on the same pair): the closest approaches
    # cluster on a few values set by the cells' geometry, so a ratio of medians can swing by a
    # cluster's step while the paths, pair by pair, keep as far from the walls
    theirs = {x["pair"]: x for x in r["rows"]["theta"]}
    both = [(x, theirs[x["pair"]]) for x in r["rows"]["mpa"] if x["pair"] in theirs]
    if both:
        ratios = "; ".join(
            f"{label} {statistics.median(a[k] / max(b[k], 1e-12) for a, b in both):.3f}"
            for label, k in (("length", "length"), ("mean cost", "cost"),
                             ("max curvature", "curvature"), ("closest approach", "clearance")))
        print(f"pair by pair, median of ours / Theta*'s: {ratios} ({len(both)} pairs)")


def plot(r, out_dir):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(matplotlib absent: no pictures)")
        return
    if not r["plots"]:
        return
    cost, res, (x0, y0) = r["cost"], r["res"], r["origin"]
    h, w = cost.shape
    known = np.argwhere(cost != 255)
    hk, wk = known.max(axis=0) - known.min(axis=0) + 1
    fig, ax = plt.subplots(figsize=(7, max(2.5, 7 * hk / wk)))
    shown = np.where(cost == 255, 128, cost).astype(float)
    ax.imshow(shown, origin="lower", cmap="Greys", extent=(x0, x0 + w * res, y0, y0 + h * res))
    known = np.argwhere(cost != 255)
    (r0, c0), (r1, c1) = known.min(axis=0), known.max(axis=0) + 1
    ax.set_xlim(x0 + c0 * res, x0 + c1 * res)
    ax.set_ylim(y0 + r0 * res, y0 + r1 * res)
    for p, colour in (("navfn", "tab:blue"), ("theta", "tab:orange"), ("mpa", "tab:red")):
        path = r["plots"][0][1][p]
        ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.5,
                label={"navfn": "NavFn", "theta": "Theta*", "mpa": "mpa_planner"}[p])
    ax.legend(loc="lower left", framealpha=0.9, fontsize=8)
    ax.set_title(f"{r['name']}: the longest pair, on the Nav2 costmap (black: lethal)")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"nav2_peers_{r['name']}.png")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    print(f"(picture: {path})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", default="", help="comma-separated: turtlebot3_world,depot,warehouse")
    ap.add_argument("--plots", default="", help="folder for one picture per map (matplotlib)")
    ap.add_argument("--changing", action="store_true",
                    help="a new costmap (a small box moved) before every plan, as on a robot")
    ap.add_argument("--cost-weight", type=float, default=None,
                    help="instead of the configuration's cost_weight (to explore it)")
    args = ap.parse_args(argv)
    args.override = {} if args.cost_weight is None else {"cost_weight": args.cost_weight}
    costmaps, nav2_peers = load_peers()
    only = {s for s in args.only.split(",") if s}
    maps = []
    for name in ("turtlebot3_world", "depot"):
        yaml_path = os.path.join(SHARED, "maps", f"{name}.yaml")
        if os.path.exists(yaml_path) and (not only or name in only):
            maps.append((name, lambda p=yaml_path: costmaps.load_map(p)))
    if not only or "warehouse" in only:
        maps.append(("warehouse", warehouse_occ))
    s = node_settings(**args.override)
    print(f"mpa_planner as the node plans: robot_radius {s.robot_radius} m, cost_threshold "
          f"{s.cost_threshold}, cost_weight {s.cost_weight}, max_planning_time "
          f"{s.max_planning_time} s; costmaps {costmaps.JAZZY_BRINGUP}; seed {args.seed}")
    for name, load in maps:
        occ, res, origin = load()
        r = run_map(name, occ, res, origin, args, costmaps, nav2_peers)
        report(r)
        if args.plots:
            plot(r, args.plots)


if __name__ == "__main__":
    main()
