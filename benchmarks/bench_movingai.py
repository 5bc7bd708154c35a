#!/usr/bin/env python3
"""
The public MovingAI grid benchmark: success, time, memory and length on maps nobody here made.

Reads MovingAI ``.map`` files and their ``.scen`` scenarios from ``--dir`` (mazes, random, rooms,
dao and sc1 game maps, https://movingai.com/benchmarks/grids.html; any mirror keeping the file
names works). Each map is planned fresh (its first plan pays for its structures), ``--pairs``
scenarios spread evenly over its buckets (short to long routes), 1 m cells, ``plan()``'s
defaults with ``time_limit``, margin 0.25 cell (0.5 on game maps). Every path is checked
exactly against the map's cells (``bench_maps.cell_clearance``); length is compared with a Lazy
Theta* any-angle reference at the margin (``anyangle.py``); a failed pair is called tight when
no route keeps ROOM_CELLS beyond the margin (passable only along a line). Prints one row per map
and the process's peak RSS. Asserts nothing; without the files it says so in one line and exits 0.

    python benchmarks/bench_movingai.py --dir DIR [--pairs 50] [--maps maze512-1-0,...]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mpa_planner.core import Scene, map_from_grid, plan  # noqa: E402
from mpa_planner.core.route import find_route  # noqa: E402

from anyangle import InflatedGrid, theta_star  # noqa: E402
from bench_maps import REFERENCE_CELLS, cell_clearance  # noqa: E402

#: map name -> margin in cells (0.25 on synthetic maps, 0.5 on game maps)
MAPS = {
    "maze512-1-0": 0.25, "maze512-4-0": 0.25,
    "random512-20-0": 0.25, "random512-40-0": 0.25,
    "8room_000": 0.25, "32room_000": 0.25, "64room_000": 0.25,
    "arena2": 0.5, "lak303d": 0.5, "den520d": 0.5, "brc202d": 0.5,
    "BigGameHunters": 0.5, "AcrosstheCape": 0.5,
}

#: a failed pair is "tight" when no route has this much room (cells) beyond the margin: a disc of
#: the margin passes only along a line there (a 1-cell gap at margin 0.5), which no curve that
#: turns can follow
ROOM_CELLS = 0.02

#: MovingAI terrain that a ground robot may cross (the rest: out of bounds, trees, water)
PASSABLE = b".GS"


def read_map(path: str) -> np.ndarray:
    """Return the occupied cells ``(H, W)`` bool of a MovingAI map, row 0 at the bottom (ROS)."""
    with open(path, "rb") as f:
        lines = f.read().split(b"\n")
    head = {ln.split()[0]: ln.split()[1:] for ln in lines[:4] if ln.strip()}
    h, w = int(head[b"height"][0]), int(head[b"width"][0])
    start = next(i for i, ln in enumerate(lines) if ln.strip() == b"map") + 1
    rows = np.frombuffer(b"".join(ln[:w] for ln in lines[start:start + h]), np.uint8)
    occupied = ~np.isin(rows.reshape(h, w), np.frombuffer(PASSABLE, np.uint8))
    return occupied[::-1].copy()


def read_scenarios(path: str, count: int, height: int):
    """
    Return ``count`` (bucket, start, goal) spread evenly over a ``.scen`` file's problems.

    Points are cell centres in metres (1 m cells, y up), from MovingAI's (x, y-down) cells.
    """
    with open(path) as f:
        rows = [ln.split("\t") for ln in f.read().splitlines()[1:] if ln.strip()]
    pick = np.unique(np.linspace(0, len(rows) - 1, count).round().astype(int))
    out = []
    for k in pick:
        b, sx, sy, gx, gy = (int(rows[k][i]) for i in (0, 4, 5, 6, 7))
        out.append((b, (sx + 0.5, height - sy - 0.5), (gx + 0.5, height - gy - 0.5)))
    return out


def peak_rss_mb() -> float:
    """Return the process's peak resident set so far, MB (Linux ru_maxrss is in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run_map(directory, name, margin_cells, pairs, time_limit, reference):
    occupied = read_map(os.path.join(directory, name + ".map"))
    h, w = occupied.shape
    grid = map_from_grid(np.where(occupied, 100, 0).astype(np.int8), 1.0, (0.0, 0.0))
    margin = margin_cells
    inflated = None
    if reference:
        sub = int(max(1, min(4, np.floor(np.sqrt(REFERENCE_CELLS / occupied.size)))))
        inflated = InflatedGrid(occupied, 1.0, (0.0, 0.0), margin, upsample=sub)
    rows = read_scenarios(os.path.join(directory, name + ".map.scen"), pairs, h)
    times, ratios, ok, bad, codes, tight = [], [], 0, 0, {}, 0
    for k, (_, s, g) in enumerate(rows):
        sc = Scene(s, g, (), grid.bounds, grid=grid)
        t0 = time.perf_counter()
        r = plan(sc, margin=margin, seed=k, time_limit=time_limit)
        times.append(time.perf_counter() - t0)
        if not r.success:
            codes[r.status] = codes.get(r.status, 0) + 1
            tight += not find_route(sc, margin + ROOM_CELLS).found
            continue
        if cell_clearance(r.path, occupied, 1.0, (0.0, 0.0)) < margin - 1e-9:
            bad += 1
            continue
        ok += 1
        if inflated is not None:
            ratios.append(r.length / theta_star(inflated, s, g))
    t = np.array(times)
    return dict(
        name=name, size=f"{w} x {h}", margin=margin, n=len(rows), ok=ok, bad=bad, codes=codes,
        tight=tight,
        first=times[0], median=float(np.median(t)), p99=float(np.percentile(t, 99)),
        tmax=float(t.max()), over=int(np.sum(t > time_limit + 0.1)),
        ratio=statistics.median(ratios) if ratios else float("nan"),
        worst=max(ratios) if ratios else float("nan"), rss=peak_rss_mb(),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dir", default=os.environ.get("MOVINGAI_DIR", ""),
                    help="folder of MovingAI .map and .map.scen files (env MOVINGAI_DIR)")
    ap.add_argument("--maps", default=",".join(MAPS), help="comma-separated map names")
    ap.add_argument("--pairs", type=int, default=50, help="scenarios per map")
    ap.add_argument("--time-limit", type=float, default=5.0, help="plan(time_limit=), s")
    ap.add_argument("--no-reference", action="store_true", help="skip the Theta* reference")
    args = ap.parse_args(argv)
    names = [m for m in args.maps.split(",") if m]
    unknown = [m for m in names if m not in MAPS]
    if unknown:
        ap.error(f"--maps: unknown map {unknown[0]!r} (known: {', '.join(MAPS)})")
    missing = [m for m in names if not os.path.exists(os.path.join(args.dir, m + ".map.scen"))]
    if not args.dir or missing:
        print(f"MovingAI files not found in --dir {args.dir!r} (e.g. {(missing or names)[0]}.map "
              "and .map.scen, from https://movingai.com/benchmarks/grids.html): skipped")
        return 0
    print(f"MovingAI maps, {args.pairs} scenarios each over the buckets, 1 m cells, "
          f"time_limit {args.time_limit:g} s, plan() defaults, seed = pair index\n")
    print("| map | cells | margin | pairs | certified success | closer than the margin | "
          "failed | of them tight | first plan s | median s | p99 s | max s | over limit + 0.1 s "
          "| median length / Theta* | worst | peak RSS MB |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        d = run_map(args.dir, name, MAPS[name], args.pairs, args.time_limit,
                    not args.no_reference)
        failed = ", ".join(f"{k} {v}" for k, v in sorted(d["codes"].items())) or "-"
        ratio, worst = ((f"{d['ratio']:.4f}", f"{d['worst']:.4f}") if d["ratio"] == d["ratio"]
                        else ("-", "-"))  # (no reference: --no-reference, or none certified)
        print(f"| {d['name']} | {d['size']} | {d['margin']:g} | {d['n']} "
              f"| {d['ok']}/{d['n']} ({100 * d['ok'] / d['n']:.0f} %) | {d['bad']} | {failed} "
              f"| {d['tight']} "
              f"| {d['first']:.2f} | {d['median']:.2f} | {d['p99']:.2f} | {d['tmax']:.2f} "
              f"| {d['over']} | {ratio} | {worst} | {d['rss']:.0f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
