"""
How big a plan's problem is: N middle points and M samples from the route, and the refinement.

:func:`size_for` chooses them (what the caller did not fix) for a plan along ``route``: on a
grid route N follows its turns (points before and after each, ``seeding``) and M its length, a
very long route is planned in windows (:mod:`~mpa_planner.core.windows`); otherwise N from the
route's turns (4 without a route) and M from N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .seeding import (CHAIN_SEED_ABOVE, FLANK_CELLS, MAX_MIDDLE_POINTS, SAMPLES_PER_PIECE,
                      TIGHTEN_ROOM_CELLS, chain_route_points, cost_route_points, grid_route_points,
                      middle_points_for, seed_clearance, seed_shortfall, tighten_chain)
from .windows import WINDOWED_ABOVE

__all__ = ["Size", "size_for", "MIN_SAMPLES_PER_PIECE"]

#: on a grid route M follows the route's length (see sample_spacing), at least
#: MIN_SAMPLES_PER_PIECE a piece; a sample's test asks for sqrt(m^2 + l^2) instead of m, which
#: costs SAMPLE_SLACK of a cell (or of the margin, if larger) where the path passes a corner
SAMPLE_SLACK = 0.02
MIN_SAMPLES_PER_PIECE = 4
MIN_GRID_SAMPLES = 50
#: below this margin (cells) the samples are spaced as at this one: at margin 0 (a Nav2 costmap,
#: whose inflation holds the robot) a path then passes a cell's corner a hair (~0.14 cell) wider,
#: with a third of the samples
MIN_BEND_CELLS = 0.5
#: at least this many samples (the paper's M) when M is chosen automatically
MIN_SAMPLES = 100
#: the samples of a grid route are between these many cells apart
MIN_SPACING_CELLS = 0.1
MAX_SPACING_CELLS = 2.0
#: on a grid route the final refinement runs at least this many iterations per turn of the route
#: (each iteration moves a run of a few middle points)
GRID_REFINE_PER_TURN = 20
#: a windowed plan's middle points at most (a sanity cap: windows keep the work linear in them)
MAX_WINDOWED_POINTS = 20_000


@dataclass(frozen=True)
class Size:
    """
    N (``n_mid``), M (``n_int``), the refinement's iterations and whether to plan in windows.

    ``grid_points`` ``(2N,)``: the middle points along a grid route (the seed), else None;
    ``seed_kind`` where they come from: ``"turns"`` (the route's turns and points graded from
    them), ``"chain"`` (its chain of cells, :func:`~.seeding.chain_route_points`), ``"taut
    chain"`` (that chain pulled taut, :func:`~.seeding.tighten_chain`), ``"cost"`` (a
    cost-aware route's) or ``""`` (none).
    """

    n_mid: int
    n_int: int
    refine: int
    windowed: bool
    grid_points: np.ndarray | None = None
    seed_kind: str = ""


def size_for(scene, args, route, plan_margin: float) -> Size:
    """Return the :class:`Size` of a plan with ``args`` (PlanArgs) along ``route`` (or None)."""
    n_mid, grid_points, kind = args.num_middle_points, None, ""
    on_grid = route is not None and route.on_grid and args.route_seed
    if n_mid is None and on_grid and (args.cost_weight > 0 or scene.grid is not None):
        grid_points, kind = _route_points(scene, args, route, plan_margin, MAX_WINDOWED_POINTS)
        n_mid = len(grid_points) // 2
    elif n_mid is None:
        n_mid = middle_points_for(route) if route is not None else 4
    n_int = args.num_interpolation_points
    if n_int is None:
        n_int = _samples(scene, args.margin, route, n_mid, grid_points is not None)
    windowed = (grid_points is not None and n_mid > WINDOWED_ABOVE
                and args.objective == "certified")
    if not windowed and grid_points is not None and n_mid > MAX_MIDDLE_POINTS:
        grid_points, kind = _route_points(scene, args, route, plan_margin, MAX_MIDDLE_POINTS)
        n_mid = len(grid_points) // 2
    refine = args.refine
    if grid_points is not None and not args.refine_given:  # a winding grid route: more to mend
        refine = max(refine, GRID_REFINE_PER_TURN * (len(route.corners) - 2)) if refine else 0
    return Size(n_mid, n_int, refine, windowed, grid_points, kind)


def _route_points(scene, args, route, plan_margin, max_points):
    """
    Return the middle points ``(2N,)`` along a grid route and their kind (see :class:`Size`).

    On a plain map the chain of cells is the seed where the usual one surely violates the margin
    along more than CHAIN_SEED_ABOVE of its curve and the chain's along under a quarter of that;
    pulled taut (with each room of TIGHTEN_ROOM_CELLS in turn) while its curve keeps the margin.
    """
    if args.cost_weight > 0:
        return cost_route_points(route, args.flank_cells / FLANK_CELLS,
                                 max_points=max_points), "cost"
    x = grid_route_points(scene, route, plan_margin, args.flank_cells, max_points=max_points)
    if scene.grid is None or max_points < MAX_WINDOWED_POINTS:
        return x, "turns"
    # where the usual seed cuts the corners of narrow corridors, the chain of cells is the seed
    # (made only then)
    spacing = 0.25 * route.resolution
    usual = seed_shortfall(scene, x, plan_margin, spacing)
    if usual <= CHAIN_SEED_ABOVE:
        return x, "turns"
    chain = chain_route_points(route)
    if chain is None or len(chain) // 2 > max_points:
        return x, "turns"
    if seed_shortfall(scene, chain, plan_margin, spacing) >= 0.25 * usual:
        return x, "turns"
    # pulled taut, and tauter with less room, while its curve still keeps the margin
    reach = int(np.ceil(plan_margin / route.resolution)) + 1
    best, kind = chain, "chain"
    for room in TIGHTEN_ROOM_CELLS:
        taut = tighten_chain(scene, best, plan_margin, room * route.resolution)
        if seed_clearance(scene, taut, spacing, reach) < plan_margin:
            break
        best, kind = taut, "taut chain"
    return best, kind


def _samples(scene, margin, route, n_mid, on_grid) -> int:
    """Return M: on a grid route by its length, else from N."""
    if not on_grid:
        return max(MIN_SAMPLES, SAMPLES_PER_PIECE * (n_mid + 1) + 1)
    circles = scene.obstacle_array
    bend = margin + (float(circles[:, 2].min()) if scene.grid is None and len(circles) else 0.0)
    spacing = sample_spacing(bend, route.resolution)
    return max(MIN_GRID_SAMPLES, MIN_SAMPLES_PER_PIECE * (n_mid + 1) + 1,
               int(np.ceil(route.length / spacing)) + 1)


def sample_spacing(bend: float, cell: float) -> float:
    """
    Return the spacing (m) of the samples along a grid route that bends round radius ``bend``.

    ``bend``: the margin on a map, margin + smallest radius among circles, at least
    MIN_BEND_CELLS; half chords l with ``sqrt(b^2 + l^2) <= b + SAMPLE_SLACK * max(cell, b)``,
    between 0.1 and 2 cells.
    """
    bend = max(bend, MIN_BEND_CELLS * cell)
    d = SAMPLE_SLACK * max(cell, bend)
    spacing = 2.0 * np.sqrt(2.0 * bend * d + d * d)
    return float(np.clip(spacing, MIN_SPACING_CELLS * cell, MAX_SPACING_CELLS * cell))
