"""
Figures in the manner of the paper's Figs 2-6 (path) and Fig. 4 (convergence). Needs matplotlib.

matplotlib is an optional extra (``pip install .[plot]``); it is imported
only when a figure is drawn.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot_path", "plot_convergence"]


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise RuntimeError(
            "figures need matplotlib: pip install 'mpa_planner[plot]' (or pip install matplotlib)"
        ) from None
    return plt


def plot_path(scene, result, path: str, shortest=None, title: str | None = None) -> None:
    """
    Draw a scene and a plan into ``path`` (PNG, SVG, PDF...).

    Obstacles (with their inflated margin), start (square), goal (star), middle points, the spline,
    and the exact shortest path (thin line) if given.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 6), dpi=120)
    margin = getattr(result, "margin", 0.0)
    _draw_world(plt, ax, scene, margin)
    if shortest is not None and shortest.reachable:
        ax.plot(
            shortest.path[:, 0],
            shortest.path[:, 1],
            "-",
            color="0.3",
            lw=0.8,
            label=f"exact shortest path ({shortest.length:.4f})",
        )
    _draw_plan(ax, scene, result)
    _frame(ax, scene, result, margin)
    ok = "feasible" if result.feasible else "NOT feasible"
    ax.set_title(
        title
        or f"{scene.name or 'scene'}: length {result.length:.6f}, clearance "
        f"{result.min_clearance:.2e} ({ok})",
        fontsize=9,
    )
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _draw_world(plt, ax, scene, margin) -> None:
    """Draw the map's occupied cells and the circles (with their margin)."""
    if scene.grid is not None:  # a map: its occupied cells
        (x0, x1), (y0, y1) = scene.grid.bounds
        ax.imshow(
            scene.grid.occupied,
            origin="lower",
            extent=(x0, x1, y0, y1),
            cmap="Greys",
            interpolation="nearest",
            vmin=0,
            vmax=1.5,
        )
    for ob in scene.obstacles:
        if margin > 0:
            ax.add_patch(
                plt.Circle((ob.x, ob.y), ob.r + margin, color="tab:orange", alpha=0.25, lw=0)
            )
        ax.add_patch(
            plt.Circle((ob.x, ob.y), ob.r, facecolor="tab:red", edgecolor="darkred", alpha=0.7)
        )


def _draw_plan(ax, scene, result) -> None:
    """Draw the path, its middle points, start and goal."""
    ax.plot(
        result.path[:, 0],
        result.path[:, 1],
        "-",
        color="tab:blue",
        lw=2,
        label=f"{result.algorithm.upper()} spline ({result.length:.4f})",
    )
    mp = np.asarray(result.middle_points).reshape(-1, 2)
    ax.plot(
        mp[:, 0],
        mp[:, 1],
        "o",
        color="tab:blue",
        mfc="white",
        ms=6 if len(mp) <= 20 else 3,
        label="middle points",
    )
    ax.plot(*scene.start, "s", color="gold", mec="k", ms=11, label="start")
    ax.plot(*scene.goal, "*", color="tab:green", mec="k", ms=16, label="goal")


def _frame(ax, scene, result, margin) -> None:
    """Fit the axes to the path, the ends and the obstacles; equal scales and a grid."""
    pts = np.vstack(
        [
            result.path.reshape(-1, 2),
            [scene.start, scene.goal],
            [[o.x - o.r - margin, o.y - o.r - margin] for o in scene.obstacles]
            or np.zeros((0, 2)),
            [[o.x + o.r + margin, o.y + o.r + margin] for o in scene.obstacles]
            or np.zeros((0, 2)),
        ]
    )
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * float(max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)


def plot_convergence(
    histories: dict, path: str, title: str = "", reference: float | None = None
) -> None:
    """
    Median and inter-quartile band of best-cost curves over seeds.

    ``histories``: label -> (seeds, T).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    for label, runs in histories.items():
        h = np.asarray(runs, dtype=float)
        h = np.where(np.isfinite(h), h, np.nan)
        it = np.arange(1, h.shape[1] + 1)
        med = np.nanmedian(h, axis=0)
        q1, q3 = np.nanpercentile(h, 25, axis=0), np.nanpercentile(h, 75, axis=0)
        (line,) = ax.plot(it, med, lw=1.5, label=f"{label} (median)")
        ax.fill_between(it, q1, q3, color=line.get_color(), alpha=0.2, lw=0)
    if reference is not None:
        ax.axhline(reference, color="k", lw=0.8, ls="--", label=f"exact optimum {reference:.4f}")
    ax.set_xlabel("iteration")
    ax.set_ylabel("best cost")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
