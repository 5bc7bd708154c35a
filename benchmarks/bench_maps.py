#!/usr/bin/env python3
"""Occupancy-grid benchmarks: grid -> circles conversion and planning time, against scene 1c.

Synthetic indoor maps (outer walls, inner walls with door gaps, furniture
blocks) at 5 cm cells; start and goal in free space. Prints figures; asserts
nothing. ``python benchmarks/bench_maps.py`` from the repository root.
"""
from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mpa_planner.core import Scene, plan, scenes  # noqa: E402
from mpa_planner.core.occupancy import grid_to_circles  # noqa: E402


def indoor_map(n: int, rng) -> np.ndarray:
    """An ``n x n`` grid (0 free, 100 occupied): outer walls, a 3 x 3 grid of rooms with doors, furniture."""
    g = np.zeros((n, n), dtype=np.int16)
    t = max(2, n // 100)                                      # wall thickness in cells
    g[:t, :], g[-t:, :], g[:, :t], g[:, -t:] = 100, 100, 100, 100
    for k in (1, 2):
        p = k * n // 3
        g[p:p + t, :] = 100
        g[:, p:p + t] = 100
        for j in range(3):                                    # a door in every wall segment
            lo = j * n // 3 + n // 12
            g[p:p + t, lo:lo + n // 10] = 0
            g[lo:lo + n // 10, p:p + t] = 0
    for _ in range(max(3, n // 25)):                          # furniture
        w, h = rng.integers(n // 40 + 1, n // 15 + 2, size=2)
        r, c = rng.integers(t + 1, n - t - h - 1), rng.integers(t + 1, n - t - w - 1)
        g[r:r + h, c:c + w] = 100
    return g


def free_point(g, res, rng, near):
    n = g.shape[0]
    while True:
        r, c = rng.integers(n // 30, n // 3 - n // 30, size=2)
        r, c = (r + near[0] * n // 3, c + near[1] * n // 3)
        win = g[max(0, r - n // 30):r + n // 30, max(0, c - n // 30):c + n // 30]
        if not win.any():
            return (c + 0.5) * res, (r + 0.5) * res


def main() -> int:
    rng = np.random.default_rng(0)
    res = 0.05
    runs = 5
    sc = scenes.get("1c")
    base = statistics.median([plan(sc, seed=s).wall_time for s in range(3 * runs)])
    print(f"## Occupancy grids ({res} m cells), default plan() settings, {runs} runs each\n")
    print(f"scene 1c (8 circles), same settings: median plan {1000 * base:.1f} ms over {3 * runs} runs\n")
    print("| map | cells occupied | circles | grid -> circles ms | grid -> Scene ms | plan ms | plan / 1c | feasible |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (100, 400, 1000):
        g = indoor_map(n, rng)
        start = free_point(g, res, rng, (0, 0))
        goal = free_point(g, res, rng, (2, 2))
        conv, full = [], []
        for _ in range(runs):
            t0 = time.perf_counter()
            gc = grid_to_circles(g, n, n, res)
            t1 = time.perf_counter()
            scene = Scene(start, goal, [tuple(c) for c in gc.circles], gc.bounds)
            full.append(time.perf_counter() - t0)
            conv.append(t1 - t0)
        results = [plan(scene, seed=s, margin=0.1) for s in range(runs)]
        t = statistics.median(r.wall_time for r in results)
        feas = sum(r.feasible for r in results)
        print(f"| {n} x {n} | {gc.occupied_cells} | {len(gc.circles)} | {1000 * statistics.median(conv):.1f} | "
              f"{1000 * statistics.median(full):.1f} | {1000 * t:.1f} | {t / base:.1f} | {feas}/{runs} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
