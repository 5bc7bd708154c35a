#!/usr/bin/env python3
"""
Core benchmarks: plan time, a per-agent MPA for comparison, obstacle scaling, quality over seeds.

Prints figures; asserts nothing. Run from the repository root:

    python benchmarks/bench_core.py                 # everything
    python benchmarks/bench_core.py --only speed    # one section: speed, mealpy, scaling, quality

The mealpy section needs the optional benchmark dependency ``pip install mealpy``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mpa_planner.core import PathCost, Scene, plan, scenes  # noqa: E402
from mpa_planner.core.shortest_path import shortest_path  # noqa: E402


def timed(fn, runs):
    ts = []
    for i in range(runs):
        t0 = time.perf_counter()
        fn(i)
        ts.append(time.perf_counter() - t0)
    return np.array(ts)


def section_speed(args):
    print("## Plan time, scene 1a (25 agents x 500 iterations = 25,000 evaluations)\n")
    print("Rounds: each plans once with every configuration (seed = round), so the machine's")
    print("speed drifts hit all alike; one warm-up plan each first.\n")
    print("| configuration | median ms | min ms | runs |")
    print("|---|---|---|---|")
    sc = scenes.get("1a")
    configs = [
        ("preset=paper, objective=certified", dict(preset="paper")),
        ("preset=paper, objective=paper", dict(preset="paper", objective="paper")),
        ("preset=paper, algorithm=pso", dict(preset="paper", algorithm="pso")),
        ("defaults (plan(scene))", dict()),
    ]
    for _, kw in configs:
        plan(sc, seed=10**6, **kw)
    ts = {label: [] for label, _ in configs}
    for i in range(args.runs):
        for label, kw in configs:
            t0 = time.perf_counter()
            plan(sc, seed=i, **kw)
            ts[label].append(time.perf_counter() - t0)
    for label, _ in configs:
        t = np.array(ts[label])
        print(f"| {label} | {1000 * np.median(t):.1f} | {1000 * t.min():.1f} | {args.runs} |")
    print()


def section_mealpy(args):
    print("## Against mealpy's OriginalMPA (per-agent loop), same objective and budget\n")
    try:
        from mealpy import MPA, FloatVar
    except ImportError:
        print("mealpy is not installed (pip install mealpy): section skipped\n")
        return
    sc = scenes.get("1a")
    cost = PathCost(sc)

    def one(x):
        return float(cost.terms(np.asarray(x)[None, :]).cost[0])

    def run_mealpy(i):
        problem = {
            "obj_func": one,
            "bounds": FloatVar(lb=cost.lower.tolist(), ub=cost.upper.tolist()),
            "minmax": "min",
            "log_to": None,
        }
        model = MPA.OriginalMPA(epoch=500, pop_size=25)
        return model.solve(problem, seed=i)

    plan(sc, preset="paper", seed=10**6)  # warm-up
    t_ours, t_mealpy = [], []
    per_round = max(1, args.runs // args.mealpy_runs)
    for i in range(args.mealpy_runs):  # interleaved, against speed drifts
        t_mealpy.extend(timed(lambda _: run_mealpy(i), 1))
        t_ours.extend(timed(lambda j: plan(sc, preset="paper", seed=i * per_round + j), per_round))
    best = run_mealpy(0).target.fitness
    print("| implementation | median s | runs |")
    print("|---|---|---|")
    print(f"| mpa_planner, preset=paper | {np.median(t_ours):.4f} | {len(t_ours)} |")
    print(
        f"| mealpy OriginalMPA, epoch=500, pop_size=25 | {np.median(t_mealpy):.3f} | "
        f"{len(t_mealpy)} |"
    )
    print(
        f"\nratio: {np.median(t_mealpy) / np.median(t_ours):.1f}x (mealpy best cost seed 0: "
        f"{best:.5f})\n"
    )


def random_obstacle_scene(k, rng):
    """``k`` small random circles in [-10, 10]^2, kept away from start (0, 0) and goal (4, 6)."""
    out = []
    while len(out) < k:
        xy = rng.uniform(-10, 10, (2 * k, 2))
        r = rng.uniform(0.02, 0.1, 2 * k)
        ok = (np.hypot(xy[:, 0], xy[:, 1]) > r + 0.3) & (
            np.hypot(xy[:, 0] - 4, xy[:, 1] - 6) > r + 0.3
        )
        out.extend(np.column_stack([xy, r])[ok].tolist())
    return Scene((0, 0), (4, 6), [tuple(o) for o in out[:k]])


def section_scaling(args):
    print("## Scaling with the number of obstacles (preset=paper, small random circles)\n")
    print("Each round plans once on every K (seed = round), so drifts of the machine's speed")
    print("hit all K alike; one warm-up plan each first.\n")
    print("| obstacles K | median ms | x K=4 | feasible | runs |")
    print("|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    ks = (4, 40, 400, 4000)
    sc = {k: random_obstacle_scene(k, rng) for k in ks}
    for k in ks:
        plan(sc[k], preset="paper", seed=10**6)
    ts = {k: [] for k in ks}
    feas = {k: [] for k in ks}
    for i in range(args.scaling_runs):
        for k in ks:
            t0 = time.perf_counter()
            feas[k].append(plan(sc[k], preset="paper", seed=i).feasible)
            ts[k].append(time.perf_counter() - t0)
    base = np.median(ts[4])
    for k in ks:
        med = np.median(ts[k])
        print(
            f"| {k} | {1000 * med:.1f} | {med / base:.2f} | {np.mean(feas[k]) * 100:.0f}% | "
            f"{args.scaling_runs} |"
        )
    print()


def section_quality(args):
    print(
        f"## Quality over {args.seeds} seeds a scene (margin 0, certified objective; paper: N = "
        "4, defaults: N from the route)\n"
    )
    print(
        "Lengths of feasible paths; 'paper' = the paper's Result column, 'exact' = tangent-graph "
        "optimum.\n"
    )
    print(
        "| settings | scene | feasible | best | median | worst | best/paper | median/paper | "
        "median/exact | median ms |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, kw in [("preset=paper", dict(preset="paper")), ("defaults", dict())]:
        for name in scenes.names():
            sc = scenes.get(name)
            exact = shortest_path(sc).length
            paper = scenes.paper_length(name)
            res = [plan(sc, seed=s, **kw) for s in range(args.seeds)]
            L = np.array([r.length if r.feasible else np.inf for r in res])
            t = np.median([r.wall_time for r in res])
            print(
                f"| {label} | {name} | {np.mean([r.feasible for r in res]) * 100:.0f}% | "
                f"{L.min():.6f} | "
                f"{np.median(L):.6f} | {L.max():.6f} | {L.min() / paper:.5f} | "
                f"{np.median(L) / paper:.5f} | "
                f"{np.median(L) / exact:.5f} | {1000 * t:.0f} |"
            )
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["speed", "mealpy", "scaling", "quality"])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--mealpy-runs", type=int, default=5)
    ap.add_argument("--scaling-runs", type=int, default=9)
    ap.add_argument("--seeds", type=int, default=30)
    args = ap.parse_args()
    print(
        f"machine: {os.cpu_count()} cores, numpy {np.__version__}, python "
        f"{sys.version.split()[0]}\n"
    )
    for name in ("speed", "mealpy", "scaling", "quality"):
        if args.only in (None, name):
            globals()[f"section_{name}"](args)


if __name__ == "__main__":
    main()
