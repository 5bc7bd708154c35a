"""
``mpa-planner`` (also ``python -m mpa_planner.core``): plan, evaluate, bench, scenes.

Exit codes: 0 success; 1 planned but no certified collision-free path (or a
failed figure); 2 bad input (scene file, arguments), with a message naming
the field and the value.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

from . import scenes
from .planner import ALGORITHMS, PRESETS, evaluate, plan
from .objective import OBJECTIVES
from .scene import SceneError
from .grid import load_map_file, scene_from_grid
from .scene_io import load_scene
from .shortest_path import shortest_path

__all__ = ["main"]


class Progress:
    """A one-line progress bar on stderr when it is a terminal; silent otherwise."""

    def __init__(self, total: int, label: str = "", stream=None, enabled=None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total, self.n, self.label = max(1, total), 0, label

    def update(self, n: int | None = None):
        self.n = self.n + 1 if n is None else n
        if self.enabled and (self.n == self.total or self.n % max(1, self.total // 100) == 0):
            frac = min(1.0, self.n / self.total)
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%")
            self.stream.flush()

    def close(self):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _scene(args):
    if getattr(args, "map", None):
        if args.start is None or args.goal is None:
            raise SceneError("--start/--goal", None, "a map needs --start X Y and --goal X Y")
        data, res, origin = load_map_file(args.map)
        return scene_from_grid(
            data,
            res,
            origin,
            start=args.start,
            goal=args.goal,
            occupied_threshold=args.occupied_threshold,
            unknown_is_occupied=not args.unknown_free,
            name=os.path.splitext(os.path.basename(args.map))[0],
        )
    if args.scene_file:
        scene = load_scene(args.scene_file)
    elif not args.scene:
        raise SceneError("scene", None, "give a built-in scene name, --scene-file or --map")
    else:
        scene = scenes.get(args.scene)
    if getattr(args, "start", None) is not None or getattr(args, "goal", None) is not None:
        scene = scene.with_endpoints(args.start, args.goal)
    return scene


def _json_value(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


def _summary(res, scene, exact):
    d = dict(
        scene=scene.name,
        algorithm=res.algorithm,
        objective=res.objective,
        margin=res.margin,
        feasible=res.feasible,
        success=res.success,
        status=res.status,
        message=res.message,
        length=res.length,
        cost=res.cost,
        violation=res.violation,
        traversal_cost=res.traversal_cost,
        min_clearance=res.min_clearance,
        path_clearance=res.path_clearance,
        evaluations=res.evaluations,
        iterations=res.iterations,
        wall_time=res.wall_time,
        seed=res.seed,
        middle_points=res.middle_points,
        exact_length=exact,
        gap_to_exact=(res.length / exact - 1.0) if (exact and math.isfinite(exact)) else None,
        paper_length=scenes.paper_length(scene.name) if scene.name in scenes.names() else None,
        start=list(scene.start),
        goal=list(scene.goal),
        path=res.path,
        settings=res.settings,
    )
    return {k: _json_value(v) for k, v in d.items()}


def _print_summary(d, out):
    w = out.write
    w(f"scene {d['scene'] or '(file)'}: start {tuple(d['start'])} -> goal {tuple(d['goal'])}\n")
    w(
        f"  {d['algorithm']} ({d['objective']} objective, margin {d['margin']}): "
        f"{'feasible' if d['feasible'] else 'NOT FEASIBLE'}\n"
    )
    if d.get("message") and not d["feasible"]:
        w(f"  {d['status']}: {d['message']}\n")
    w(
        f"  length {float(d['length']):.6f}   cost {float(d['cost']):.6f}   violation "
        f"{float(d['violation']):.3g}\n"
    )
    w(
        f"  certified min clearance {float(d['min_clearance']):.6g}   path polyline clearance "
        f"{float(d['path_clearance']):.6g}\n"
    )
    if d.get("exact_length") not in (None, "inf"):
        w(
            f"  exact shortest path {d['exact_length']:.6f}  (gap "
            f"{100 * d['gap_to_exact']:+.3f}%)\n"
        )
    if d.get("paper_length"):
        w(f"  paper's Result {d['paper_length']:.6f}\n")
    if d["evaluations"] > 1:
        w(
            f"  {d['evaluations']} evaluations, {d['iterations']} iterations, "
            f"{1000 * d['wall_time']:.1f} ms, "
            f"seed {d['seed']}\n"
        )
    if d["middle_points"]:
        w(
            f"  {len(d['middle_points'])} middle points "
            + ", ".join(f"({x:.6f}, {y:.6f})" for x, y in d["middle_points"][:8])
            + (" ..." if len(d["middle_points"]) > 8 else "")
            + "\n"
        )


def cmd_scenes(args, out):
    for name in scenes.names():
        sc = scenes.get(name)
        out.write(
            f"{name}: goal {sc.goal}, {len(sc.obstacles)} obstacles, paper Result "
            f"{scenes.paper_length(name):.6f}\n"
        )
    return 0


def _check_plotting(option: str, path) -> None:
    """Say at once (before planning) when a figure is asked for and matplotlib is missing."""
    if path:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise SceneError(option, path, "figures need matplotlib: pip install "
                             "'mpa_planner[plot]' (or pip install matplotlib)") from None


def cmd_plan(args, out):
    _check_plotting("--plot", args.plot)
    scene = _scene(args)
    kw = {
        k: getattr(args, k)
        for k in (
            "num_agents",
            "max_iterations",
            "num_middle_points",
            "num_interpolation_points",
            "penalty",
            "cost_weight",
            "inflation_radius",
            "cost_scaling_factor",
        )
        if getattr(args, k, None) is not None
    }
    total = (args.max_iterations or PRESETS[args.preset]["max_iterations"]) + PRESETS[args.preset][
        "refine"
    ]
    bar = Progress(total, "planning", enabled=None if args.progress is None else args.progress)
    res = plan(
        scene,
        args.algorithm,
        preset=args.preset,
        seed=args.seed,
        margin=args.margin,
        objective=args.objective,
        callback=lambda it, f, x: bar.update(it + 1) and False,
        **kw,
    )
    bar.close()
    exact = _exact_length(scene, args.margin)
    d = _summary(res, scene, exact)
    if args.json:  # one object on one line (`| jq` shows it indented)
        json.dump(d, out, separators=(",", ":"))
        out.write("\n")
    else:
        _print_summary(d, out)
    if args.plot and not _figure(args, scene, res, exact is not None, out):
        return 2
    return 0 if res.success else 1


def _exact_length(scene, margin):
    """Return the exact shortest path's length among the scene's circles (None on a map)."""
    try:
        return (shortest_path(scene, margin=margin).length
                if len(scene.obstacles) <= 200 and scene.grid is None else None)
    except SceneError:
        return None


def _figure(args, scene, res, with_shortest: bool, out) -> bool:
    """Write ``--plot``'s figure (with the exact shortest path); False (said) if it failed."""
    from .plotting import plot_path

    try:
        plot_path(scene, res, args.plot,
                  shortest=shortest_path(scene, margin=args.margin) if with_shortest else None)
    except RuntimeError as e:
        sys.stderr.write(f"mpa-planner: error: --plot: {e}\n")
        return False
    if not args.json:
        out.write(f"  figure written to {args.plot}\n")
    return True


def _parse_points(text):
    try:
        pts = [tuple(float(v) for v in p.split(",")) for p in text.replace(";", " ").split()]
    except ValueError:
        raise SceneError("middle_points", text, "write them as 'x1,y1 x2,y2 ...'") from None
    if not pts or any(len(p) != 2 for p in pts):
        raise SceneError("middle_points", text, "write them as 'x1,y1 x2,y2 ...'")
    return pts


def cmd_evaluate(args, out):
    scene = _scene(args)
    if args.paper:
        if scene.name not in scenes.names():
            raise SceneError("--paper", scene.name, "only for the built-in scenes")
        pts = scenes.paper_middle_points(scene.name)
    elif args.middle_points:
        pts = _parse_points(args.middle_points)
    else:
        raise SceneError(
            "middle_points", None, "give --middle-points 'x1,y1 x2,y2 ...' or --paper"
        )
    res = evaluate(
        scene,
        pts,
        num_interpolation_points=args.num_interpolation_points or 100,
        penalty=args.penalty if args.penalty is not None else 100.0,
        margin=args.margin,
        objective=args.objective,
    )
    d = _summary(res, scene, None)
    for k in (
        "evaluations",
        "iterations",
        "wall_time",
        "seed",
        "settings",
        "exact_length",
        "gap_to_exact",
        "algorithm",
    ):
        d.pop(k, None)
    if args.json:
        json.dump(d, out, separators=(",", ":"))
        out.write("\n")
    else:
        d.update(evaluations=0, iterations=0, wall_time=0.0, seed=None, algorithm="evaluate")
        _print_summary(d, out)
    return 0 if res.feasible else 1


def cmd_bench(args, out):
    from .experiments import write_all

    _check_plotting("--convergence-plot", args.convergence_plot)
    tables = [t.strip() for t in args.tables.split(",") if t.strip()]
    bad = [t for t in tables if t not in ("1", "2", "3", "4")]
    if bad:
        raise SceneError("--tables", args.tables, "choose from 1,2,3,4")
    runs_per = {"1": 6, "2": 7, "3": 6, "4": 28}
    total = args.seeds * sum(runs_per[t] for t in tables) * len(args.objectives)
    bar = Progress(total, "bench", enabled=None if args.progress is None else args.progress)
    paths = write_all(
        args.out,
        seeds=args.seeds,
        objectives=tuple(args.objectives),
        tables=tuple(tables),
        progress=bar.update,
        header=f"Written by `mpa-planner bench --seeds {args.seeds}`.\n",
    )
    bar.close()
    if args.convergence_plot:
        from .experiments import run_config
        from .plotting import plot_convergence

        sc = scenes.get("1a")
        ex = shortest_path(sc).length
        hist = {
            lbl: run_config(
                lbl, sc, args.seeds, ex, keep_history=True, preset="paper", algorithm=alg
            ).histories
            for lbl, alg in (("MPA", "mpa"), ("PSO", "pso"))
        }
        plot_convergence(
            hist,
            args.convergence_plot,
            reference=ex,
            title=f"scene 1a, 25 agents, 500 iterations, {args.seeds} seeds",
        )
        paths.append(args.convergence_plot)
    for p in paths:
        out.write(f"wrote {p}\n")
    return 0


def build_parser():
    """Return the ``mpa-planner`` argument parser: scenes, plan, evaluate, bench."""
    ap = argparse.ArgumentParser(
        prog="mpa-planner",
        description="Marine Predators Algorithm path planning "
        "(the paper's method, certified collision-free).",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("scenes", help="list the built-in scenes")
    _plan_args(sub.add_parser("plan", help="plan a path"))
    p = sub.add_parser("evaluate", help="evaluate given middle points")
    _scene_args(p)
    p.add_argument("--middle-points", help="'x1,y1 x2,y2 ...'")
    p.add_argument("--paper", action="store_true", help="the middle points of the paper's table")
    p = sub.add_parser("bench", help="the paper's experiments as Markdown tables (--out)")
    p.add_argument("--seeds", type=int, default=30)
    p.add_argument("--out", default="tables",
                   help="folder for the tables (default: tables; the repository's are in docs)")
    p.add_argument("--tables", default="1,2,3,4", help="comma list of 1 (Tables 1 and 5), 2, 3, 4")
    p.add_argument("--objectives", nargs="+", choices=OBJECTIVES, default=list(OBJECTIVES))
    p.add_argument(
        "--convergence-plot", metavar="FILE", help="also draw Fig. 4 (MPA vs PSO on 1a)"
    )
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None)
    return ap


def _scene_args(p) -> None:
    """Add what names a scene and how it is measured (plan and evaluate)."""
    p.add_argument("scene", nargs="?", help=f"built-in scene: {', '.join(scenes.names())}")
    p.add_argument(
        "--scene-file", help="scene file (.json, .yaml): start, goal, obstacles, bounds"
    )
    p.add_argument(
        "--map",
        metavar="FILE.yaml",
        help="a map_server map (YAML + PGM): its occupied "
        "cells are the obstacles, its extent the bounds (needs --start and --goal)",
    )
    p.add_argument("--start", type=float, nargs=2, metavar=("X", "Y"), help="start (m)")
    p.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"), help="goal (m)")
    p.add_argument(
        "--occupied-threshold",
        type=int,
        default=65,
        help="map cells with occupancy >= this (percent) are obstacles",
    )
    p.add_argument(
        "--unknown-free", action="store_true", help="unknown map cells (-1) are free"
    )
    p.add_argument(
        "--margin", type=float, default=0.0, help="clearance kept from obstacles (m)"
    )
    p.add_argument("--objective", choices=OBJECTIVES, default="certified")
    p.add_argument("--num-interpolation-points", type=int)
    p.add_argument("--penalty", type=float)
    p.add_argument("--json", action="store_true", help="machine-readable output")


def _plan_args(p) -> None:
    """Add the ``plan`` command's arguments."""
    _scene_args(p)
    p.add_argument(
        "--cost-weight", type=float, help="add cost_weight * integral of the ground's cost "
        "squared along the path (Nav2's inflation formula on the exact distance field; 0: "
        "shortest path)")
    p.add_argument("--inflation-radius", type=float,
                   help="m, how far from an obstacle the cost reaches (default 0.70)")
    p.add_argument("--cost-scaling-factor", type=float,
                   help="1/m, how fast the cost decays (default 3.0)")
    p.add_argument("--algorithm", choices=ALGORITHMS)
    p.add_argument("--preset", choices=tuple(PRESETS), default="default")
    p.add_argument("--seed", type=int)
    p.add_argument("--num-agents", type=int)
    p.add_argument("--max-iterations", type=int)
    p.add_argument("--num-middle-points", type=int)
    p.add_argument("--plot", metavar="FILE", help="write a figure of the path (needs matplotlib)")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: only on a terminal)",
    )


def main(argv=None, out=None) -> int:
    out = out or sys.stdout
    args = build_parser().parse_args(argv)
    try:
        code = {
            "scenes": cmd_scenes,
            "plan": cmd_plan,
            "evaluate": cmd_evaluate,
            "bench": cmd_bench,
        }[args.command](args, out)
        out.flush()
        return code
    except (SceneError, ValueError) as e:  # bad input: one line naming it (seed=-5, ...)
        sys.stderr.write(f"mpa-planner: error: {e}\n")
        return 2
    except BrokenPipeError:  # `mpa-planner scenes | head`: the reader left; no traceback
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
