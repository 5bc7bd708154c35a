"""
The paper's experiments (Tables 1-5) over many seeds, as Markdown beside the paper's numbers.

Every table row is a configuration run for ``seeds`` seeds (0 .. seeds-1);
statistics are over the lengths of the runs' paths (those with a finite
cost): mean, std, best, worst, the optimality gap of the median to the exact
shortest path, and the median wall time; beside them two rates: certified
feasible (the continuous curve keeps the margin) and "V = 0" (no sample
inside an obstacle: the paper's own acceptance).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import scenes
from .planner import plan
from .shortest_path import shortest_path

__all__ = [
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "PAPER_TABLE4",
    "Row",
    "run_config",
    "table_scenes",
    "table_agents",
    "table_middle_points",
    "table_pso",
    "markdown",
    "write_all",
]

PAPER_TABLE2 = {
    10: (7.547240, 11.053363),
    15: (7.546858, 15.822105),
    20: (7.546753, 21.370520),
    25: (7.546620, 26.456755),
    30: (7.546609, 31.438441),
    40: (7.546380, 42.970323),
    50: (7.545805, 51.397946),
}
PAPER_TABLE3 = {
    2: (7.547740, 25.573069),
    3: (7.546996, 26.190904),
    4: (7.546620, 26.456755),
    6: (7.546692, 26.644421),
    9: (7.639523, 26.782447),
    12: (7.645375, 26.973696),
}
PAPER_TABLE4 = {
    10: (7.708715, 21.657349),
    15: (7.693902, 23.730421),
    20: (7.571579, 24.388451),
    25: (7.561598, 31.448218),
    30: (7.561551, 31.646596),
    40: (7.548479, 39.384715),
    50: (7.548475, 51.397946),
}


@dataclass
class Row:
    label: str
    lengths: np.ndarray  # (seeds,), inf where the cost is infinite
    feasible: np.ndarray  # (seeds,) bool, certified
    samples_clear: np.ndarray  # (seeds,) bool, V == 0 with a finite cost
    evaluations: int
    wall_time: float  # median s
    exact: float
    paper: float | None = None
    paper_time: float | None = None
    histories: list | None = None

    def stats(self) -> dict:
        ok = self.lengths[np.isfinite(self.lengths)]
        nan = float("nan")
        return dict(
            feasible=float(self.feasible.mean()),
            clear=float(self.samples_clear.mean()),
            mean=float(ok.mean()) if len(ok) else nan,
            std=float(ok.std(ddof=1)) if len(ok) > 1 else nan,
            best=float(ok.min()) if len(ok) else nan,
            worst=float(ok.max()) if len(ok) else nan,
            median=float(np.median(ok)) if len(ok) else nan,
        )


def run_config(label, scene, seeds, exact, progress=None, keep_history=False, **kw) -> Row:
    lengths, feas, clear, times, hist, nfev = [], [], [], [], [], 0
    for s in range(seeds):
        t0 = time.perf_counter()
        r = plan(scene, seed=s, **kw)
        times.append(time.perf_counter() - t0)
        finite = bool(np.isfinite(r.cost))
        lengths.append(r.length if finite else np.inf)
        feas.append(r.feasible)
        clear.append(finite and r.violation == 0.0)
        nfev = r.evaluations
        if keep_history:
            hist.append(r.history)
        if progress:
            progress()
    return Row(
        label,
        np.array(lengths),
        np.array(feas),
        np.array(clear),
        nfev,
        float(np.median(times)),
        exact,
        histories=hist if keep_history else None,
    )


def _exact(name):
    return shortest_path(scenes.get(name)).length


def table_scenes(seeds, objective, progress=None):
    """Tables 1 and 5: the six scenes with the paper's MPA (preset 'paper')."""
    rows = []
    for name in scenes.names():
        row = run_config(
            name,
            scenes.get(name),
            seeds,
            _exact(name),
            progress,
            preset="paper",
            objective=objective,
        )
        row.paper = scenes.paper_length(name)
        rows.append(row)
    return rows


def table_agents(seeds, objective, progress=None, agents=(10, 15, 20, 25, 30, 40, 50)):
    """Table 2: number of search agents on scene 1a."""
    sc, ex, rows = scenes.get("1a"), _exact("1a"), []
    for n in agents:
        row = run_config(
            f"{n} agents",
            sc,
            seeds,
            ex,
            progress,
            preset="paper",
            objective=objective,
            num_agents=n,
        )
        row.paper, row.paper_time = PAPER_TABLE2.get(n, (None, None))
        rows.append(row)
    return rows


def table_middle_points(seeds, objective, progress=None, counts=(2, 3, 4, 6, 9, 12)):
    """Table 3: number of middle points on scene 1a."""
    sc, ex, rows = scenes.get("1a"), _exact("1a"), []
    for n in counts:
        row = run_config(
            f"N = {n}",
            sc,
            seeds,
            ex,
            progress,
            preset="paper",
            objective=objective,
            num_middle_points=n,
        )
        row.paper, row.paper_time = PAPER_TABLE3.get(n, (None, None))
        rows.append(row)
    return rows


def table_pso(seeds, objective, progress=None, sizes=(10, 15, 20, 25, 30, 40, 50), iterations=500):
    """
    Table 4: PSO population sizes against MPA on 1a, at equal iterations and at equal evaluations.

    MPA evaluates its population twice an iteration, PSO once (plus once at the start), so
    equal evaluations means PSO with ``2T - 1`` iterations or MPA with ``T / 2``.
    """
    sc, ex, rows = scenes.get("1a"), _exact("1a"), []
    for n in sizes:
        for label, kw in (
            (f"PSO {n}, {iterations} it", dict(algorithm="pso", max_iterations=iterations)),
            (
                f"PSO {n}, {2 * iterations - 1} it (= MPA evals)",
                dict(algorithm="pso", max_iterations=2 * iterations - 1),
            ),
            (f"MPA {n}, {iterations} it", dict(algorithm="mpa", max_iterations=iterations)),
            (
                f"MPA {n}, {iterations // 2} it (= PSO evals)",
                dict(algorithm="mpa", max_iterations=iterations // 2),
            ),
        ):
            row = run_config(
                label,
                sc,
                seeds,
                ex,
                progress,
                preset="paper",
                objective=objective,
                num_agents=n,
                **kw,
            )
            if label.startswith("PSO") and f"{iterations} it" in label and "=" not in label:
                row.paper, row.paper_time = PAPER_TABLE4.get(n, (None, None))
            elif label.startswith("MPA") and "=" not in label:
                row.paper, row.paper_time = PAPER_TABLE2.get(n, (None, None))
            rows.append(row)
    return rows


def markdown(title: str, rows, note: str = "") -> str:
    out = [f"### {title}", ""]
    if note:
        out += [note, ""]
    out.append(
        "| configuration | evaluations | certified feasible | V = 0 | mean | std | best | worst | "
        "median gap to exact | median time (s) | paper Result | paper time (s) |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        s = r.stats()

        def f(v):
            return f"{v:.6f}" if np.isfinite(v) else "–"
        gap = s["median"] / r.exact - 1.0 if np.isfinite(s["median"]) else float("nan")
        out.append(
            f"| {r.label} | {r.evaluations} | {100 * s['feasible']:.0f}% | "
            f"{100 * s['clear']:.0f}% | "
            f"{f(s['mean'])} | "
            f"{s['std']:.2e} | {f(s['best'])} | {f(s['worst'])} | "
            f"{'–' if not np.isfinite(gap) else f'{100 * gap:+.3f}%'} | {r.wall_time:.3f} | "
            f"{'' if r.paper is None else f'{r.paper:.6f}'} | "
            f"{'' if r.paper_time is None else f'{r.paper_time:.2f}'} |"
        )
    return "\n".join(out) + "\n"


def write_all(
    out_dir: str,
    seeds: int = 30,
    objectives=("paper", "certified"),
    tables=("1", "2", "3", "4"),
    progress=None,
    header: str = "",
) -> list[str]:
    """Run the chosen tables for both objectives, write ``out_dir/table*.md``, return the paths."""
    import os

    os.makedirs(out_dir, exist_ok=True)
    written = []
    specs = {
        "1": (
            "table1-5-scenes.md",
            "Tables 1 and 5: the six scenes (MPA, preset paper)",
            table_scenes,
        ),
        "2": ("table2-agents.md", "Table 2: number of search agents, scene 1a", table_agents),
        "3": (
            "table3-middle-points.md",
            "Table 3: number of middle points, scene 1a",
            table_middle_points,
        ),
        "4": ("table4-pso.md", "Table 4: PSO against MPA, scene 1a", table_pso),
    }
    for key in tables:
        fname, title, fn = specs[key]
        parts = [
            f"## {title}\n",
            header,
            f"{seeds} seeds a row (0..{seeds - 1}); length statistics over the "
            "runs with a finite cost; certified feasible: the continuous path keeps "
            "the margin; V = 0: no sample inside an obstacle (the paper's test); "
            "gap = median / exact shortest path - 1.\n",
        ]
        for obj in objectives:
            rows = fn(seeds, obj, progress)
            parts.append(markdown(f"objective = {obj}", rows))
        path = os.path.join(out_dir, fname)
        with open(path, "w", encoding="utf-8") as f:
            f.write("\n".join(parts))
        written.append(path)
    return written
