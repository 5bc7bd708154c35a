#!/usr/bin/env python3
"""
Planning on occupancy maps: certified success, clearance against the cells, length, time.

Maps: the two map_server maps of ``../shared/maps`` (when present) and synthetic ones of
:mod:`mpa_planner.core.synthetic_maps` (rooms with 1-cell walls and doors, a maze, a warehouse, a
forest), plus 4000 random circles. For each, ``--pairs`` seeded start/goal pairs whose cells keep
the margin plus a quarter cell and that are connected at the margin (the planner's own connectivity
test, which is exact on the map's cell lattice). Every returned path is checked against the
occupied cells themselves (exact segment-to-square distances written here). Length is compared with
an independent any-angle reference, Lazy Theta* on the inflated grid (``anyangle.py``: its free
cells are at least the margin from the occupied squares by an optimistic bound, and its paths may
touch them, so it is, if anything, shorter than the best path that keeps the margin), and with the
planner's own route seed. Prints figures; asserts nothing.

    python benchmarks/bench_maps.py [--pairs 20] [--only rooms,maze]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mpa_planner.core import Scene, load_map_file, map_from_grid, plan, scenes  # noqa: E402
from mpa_planner.core import synthetic_maps as synthetic  # noqa: E402
from mpa_planner.core.geometry import segment_box_distances  # noqa: E402
from mpa_planner.core.route import find_route  # noqa: E402
from mpa_planner.core.shortest_path import shortest_path  # noqa: E402

# benchmarks/ is on sys.path as the script's folder
from anyangle import InflatedGrid, theta_star  # noqa: E402

#: the Theta* reference cuts the cells into sub-cells up to about this many in all
REFERENCE_CELLS = 1_000_000

SHARED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "maps")


def cell_clearance(path, occupied, res, origin):
    """
    Return the exact distance of the polyline ``(K, 2)`` to every occupied cell's square.

    A k-d tree of all occupied cell centres picks, for each segment, the cells that can be within
    2 m of it.
    """
    rows, cols = np.nonzero(occupied)
    centres = np.column_stack([origin[0] + (cols + 0.5) * res, origin[1] + (rows + 0.5) * res])
    tree = cKDTree(centres)
    z = path[:, 0] + 1j * path[:, 1]
    a, b = z[:-1], z[1:]
    mid = 0.5 * (a + b)
    lists = tree.query_ball_point(np.column_stack([mid.real, mid.imag]), 0.5 * np.abs(b - a) + 2.0)
    best = np.inf
    for i, idx in enumerate(lists):
        if idx:
            c = centres[idx, 0] + 1j * centres[idx, 1]
            best = min(best, float(segment_box_distances(a[i] - c, b[i] - c, 0.5 * res).min()))
    return best


def map_cases(only):
    cases = []
    for name in ("turtlebot3_world", "depot"):
        path = os.path.join(SHARED, name + ".yaml")
        if os.path.exists(path):
            data, res, origin = load_map_file(path)
            cases.append((name, data, res, origin[:2], 0.15))
    for name, margin_cells in (
        ("rooms", 0.25),
        ("maze", 0.5),
        ("warehouse", 5.0),
        ("forest", 3.0),
    ):
        data, res = synthetic.MAPS[name](0)
        cases.append((name, data, res, (0.0, 0.0), margin_cells * res))
    return [c for c in cases if not only or c[0] in only]


def pairs_on(grid, margin, count, rng):
    clr = grid.centre_clearance()
    free = np.argwhere(clr >= margin + 0.25 * grid.resolution)
    out, tries = [], 0
    while len(out) < count and tries < 50 * count:
        tries += 1
        (i0, j0), (i1, j1) = free[rng.integers(len(free), size=2)]
        s, g = grid.cell_centres([i0, i1], [j0, j1])
        if np.hypot(*(s - g)) < 5 * grid.resolution:
            continue
        sc = Scene(tuple(s), tuple(g), (), grid.bounds, grid=grid)
        route = find_route(sc, margin)
        if route.found:
            out.append((sc, route))
    return out


def run_map(name, data, res, origin, margin, count, seed, reference=True):
    grid = map_from_grid(data, res, origin)
    # sub-cells for the reference, up to about REFERENCE_CELLS in all
    sub = int(max(1, min(4, np.floor(np.sqrt(REFERENCE_CELLS / data.size)))))
    inflated = None
    if reference:
        inflated = InflatedGrid(grid.occupied, res, origin, margin, upsample=sub)
    t0 = time.perf_counter()
    grid.clearance_lattice()
    build = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    cases = pairs_on(grid, margin, count, rng)
    ok, bad_cells, ratios, ref_ratios, route_ref, times, ns = 0, 0, [], [], [], [], []
    for k, (sc, route) in enumerate(cases):
        r = plan(sc, margin=margin, seed=k)
        times.append(r.wall_time)
        ns.append(r.settings.get("num_middle_points", 0))
        ref = theta_star(inflated, sc.start, sc.goal) if reference else float("nan")
        route_ref.append(route.length / ref)
        if r.success:
            ok += 1
            ratios.append(r.length / route.length)
            ref_ratios.append(r.length / ref)
            if cell_clearance(r.path, grid.occupied, res, origin) < margin - 1e-9:
                bad_cells += 1
    return dict(
        name=name,
        size=f"{data.shape[1]} x {data.shape[0]}",
        res=res,
        margin=margin,
        n=len(cases),
        ok=ok,
        bad=bad_cells,
        ratio=statistics.median(ratios) if ratios else float("nan"),
        worst=max(ratios) if ratios else float("nan"),
        ref=statistics.median(ref_ratios) if ref_ratios else float("nan"),
        ref_worst=max(ref_ratios) if ref_ratios else float("nan"),
        upsample=sub,
        route_ref=statistics.median(route_ref) if route_ref else float("nan"),
        time=statistics.median(times),
        n_mid=statistics.median(ns),
        build=build,
        squares=len(grid.exposed_squares()),
    )


def run_circles(count, seed):
    rng = np.random.default_rng(seed)
    ok, n, times = 0, 0, []
    for k in range(count):
        obs = np.column_stack([rng.uniform(-10, 10, (4000, 2)), rng.uniform(0.02, 0.1, 4000)])
        s, g = rng.uniform(-9.5, 9.5, 2), rng.uniform(-9.5, 9.5, 2)
        if (
            np.min(np.hypot(*(obs[:, :2] - s).T) - obs[:, 2]) < 0.05
            or np.min(np.hypot(*(obs[:, :2] - g).T) - obs[:, 2]) < 0.05
        ):
            continue
        sc = Scene(tuple(s), tuple(g), [tuple(o) for o in obs])
        if not find_route(sc, 0.0).found:
            continue
        n += 1
        r = plan(sc, seed=k)
        times.append(r.wall_time)
        ok += r.success
    return dict(
        name="4000 circles", n=n, ok=ok, time=statistics.median(times) if times else float("nan")
    )


def circles_200(k):
    """200 random circles (r 0.1-0.5 in [-10, 10]^2, draw ``k``), start (-8, -8), goal (8, 8)."""
    rng = np.random.default_rng(k)
    obs = []
    while len(obs) < 200:
        c, r = rng.uniform(-10, 10, 2), rng.uniform(0.1, 0.5)
        if min(np.hypot(*(c + 8)), np.hypot(*(c - 8))) >= r + 0.3:
            obs.append((c[0], c[1], r))
    return Scene((-8.0, -8.0), (8.0, 8.0), obs)


def run_circles_200(count):
    """Defaults against the exact optimum (tangent visibility graph, O(K^3): seconds a scene)."""
    ratios, times, ok = [], [], 0
    for k in range(count):
        sc = circles_200(k)
        best = shortest_path(sc, margin=0.0).length
        r = plan(sc, seed=k)
        times.append(r.wall_time)
        if r.success:
            ok += 1
            ratios.append(r.length / best)
    return dict(
        n=count,
        ok=ok,
        ratio=statistics.median(ratios),
        worst=max(ratios),
        time=statistics.median(times),
        tmax=max(times),
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--only", default="", help="comma list of map names (and 'circles', 'circles200')"
    )
    ap.add_argument("--no-reference", action="store_true", help="skip the Theta* reference")
    args = ap.parse_args(argv)
    only = set(filter(None, args.only.split(",")))
    t1c = [plan(scenes.get("1c"), seed=k).wall_time for k in range(10)]
    ref = statistics.median(t1c)
    print(f"scene 1c, defaults: median plan {1000 * ref:.1f} ms (10 seeds)\n")
    print(
        "| map | cells | m | margin | pairs | certified success | paths closer than the margin "
        "(cells) | median length / Theta* | worst (sub-cells) | route / Theta* "
        "| median length / route "
        "| median N | median plan ms | / 1c | lattice ms |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for case in map_cases(only):
        d = run_map(*case, args.pairs, args.seed, reference=not args.no_reference)
        print(
            f"| {d['name']} | {d['size']} | {d['res']:g} | {d['margin']:.3g} m | {d['n']} "
            f"| {d['ok']}/{d['n']} ({100 * d['ok'] / max(d['n'], 1):.0f} %) | {d['bad']} "
            f"| {d['ref']:.4f} | {d['ref_worst']:.4f} ({d['upsample']}) | {d['route_ref']:.4f} "
            f"| {d['ratio']:.4f} "
            f"| {d['n_mid']:.0f} | {1000 * d['time']:.0f} "
            f"| {d['time'] / ref:.1f} | {1000 * d['build']:.0f} |",
            flush=True,
        )
    if not only or "circles200" in only:
        d = run_circles_200(min(args.pairs, 10))
        print(
            f"\n200 random circles (r 0.1-0.5, (-8, -8) to (8, 8), margin 0), {d['n']} draws: "
            "certified "
            f"success {d['ok']}/{d['n']}, median length / exact optimum {d['ratio']:.4f} (worst "
            f"{d['worst']:.4f}), median plan {1000 * d['time']:.0f} ms (max "
            f"{1000 * d['tmax']:.0f})",
            flush=True,
        )
    if not only or "circles" in only:
        d = run_circles(args.pairs, args.seed)
        print(
            "\n4000 random circles (r 0.02-0.1 in [-10, 10]^2, margin 0): certified success "
            f"{d['ok']}/{d['n']}, "
            f"median plan {1000 * d['time']:.0f} ms"
        )


if __name__ == "__main__":
    main()
