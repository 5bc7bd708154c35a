#!/usr/bin/env python3
"""
Long winding routes: planning time and memory against the route's length and turns.

Perfect mazes of growing size (corridors ``--corridor`` cells wide, 1 m cells, margin 0.25 cell),
each planned from one corner to the opposite one with ``plan()``'s defaults (and ``--time-limit``
if given). Prints the route (length, turns), N, windows, time, peak RSS of the process so far,
certified success, length / route and the exact clearance of the path to the cells. Asserts
nothing.

    python benchmarks/bench_long_routes.py [--sizes 8,16,24,32] [--corridor 4] [--time-limit 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mpa_planner.core import Scene, map_from_grid, plan  # noqa: E402
from mpa_planner.core import synthetic_maps as synthetic  # noqa: E402
from mpa_planner.core.route import find_route  # noqa: E402

from bench_maps import cell_clearance  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="8,16,24,32", help="maze passages a side, comma-separated")
    ap.add_argument("--corridor", type=int, default=4, help="corridor width, cells")
    ap.add_argument("--time-limit", type=float, default=None, help="plan(time_limit=), s")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"mazes with {args.corridor}-cell corridors, 1 m cells, margin 0.25 m, corner to corner"
          + (f", time_limit {args.time_limit:g} s" if args.time_limit else ""))
    print("| passages | cells | route m | turns | N | windows | plan s | peak RSS MB | certified "
          "| length / route | clearance to cells m |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in (int(v) for v in args.sizes.split(",")):
        data, res = synthetic.maze(args.seed, rows=n, cols=n, corridor=args.corridor)
        grid = map_from_grid(data, res)
        margin = 0.25 * res
        s, g = grid.cell_centres([1, data.shape[0] - 2], [1, data.shape[1] - 2])
        sc = Scene(tuple(s), tuple(g), (), grid.bounds, grid=grid)
        route = find_route(sc, margin)
        t0 = time.perf_counter()
        r = plan(sc, margin=margin, seed=args.seed, time_limit=args.time_limit)
        dt = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        clr = cell_clearance(r.path, grid.occupied, res, (0.0, 0.0)) if r.success else np.nan
        print(f"| {n} x {n} | {data.shape[1]} x {data.shape[0]} | {route.length:.0f} "
              f"| {len(route.corners) - 2} | {r.settings.get('num_middle_points', 0)} "
              f"| {r.settings.get('windows', 1)} | {dt:.2f} | {rss:.0f} | {r.success} "
              f"| {r.length / route.length:.4f} | {clr:.3f} |", flush=True)


if __name__ == "__main__":
    main()
