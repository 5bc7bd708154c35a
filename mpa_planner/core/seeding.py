"""
Route seeding: how many middle points a route needs, and an initial guess of them.

The metaheuristic alone often settles in a longer homotopy class (a route
round the other side of an obstacle), and with a few middle points it cannot
follow a route with many turns. The route (:mod:`~mpa_planner.core.route`)
shows both; middle points on it, refined briefly, seed one MPA population.

- Tangent-graph routes (circle scenes): ``N`` = ``POINTS_PER_TURN`` a turn of
  the simplified route + ``EXTRA_POINTS`` (at least the paper's 4); the better
  of equal arc-length fractions and "every turn a point, the rest spread over
  the legs", on the paper's uniform knot parameters.
- Grid routes (maps, many circles): :func:`grid_route_points` sets ``N`` itself:
  every turn (moved outwards where there is room), points graded along each leg
  from both ends, and a point where a leg grazes an obstacle; the spline's knot
  parameters follow the chord lengths (:func:`chord_parameters`), so a spline
  through long legs and tight turns does not overshoot.
"""

from __future__ import annotations

import numpy as np

from .refine import refine_population
from .windows import whole_spline

__all__ = [
    "cost_route_points",
    "route_points",
    "corner_points",
    "middle_points_for",
    "route_guess",
    "seed_points",
    "chord_parameters",
    "grid_route_points",
    "chain_route_points",
    "seed_shortfall",
    "seed_clearance",
    "tighten_chain",
    "push_clear",
    "clearance_estimate",
    "MIN_MIDDLE_POINTS",
    "MAX_MIDDLE_POINTS",
    "SAMPLES_PER_PIECE",
]

#: fewest middle points chosen automatically (the paper's N)
MIN_MIDDLE_POINTS = 4
#: most middle points chosen automatically
MAX_MIDDLE_POINTS = 160
#: middle points per turn of the simplified route, and added to them
POINTS_PER_TURN = 3
EXTRA_POINTS = 1
#: interpolation points per spline piece when M is chosen automatically (at least 100 in all)
SAMPLES_PER_PIECE = 16
#: iterations and initial step (fraction of the bounds) of the seed's refinement
SEED_REFINE_ITERATIONS = 50
SEED_REFINE_SIGMA = 0.002
#: how far (in cells) before and after a turn of a grid route a point pins the curve
FLANK_CELLS = 1.5
#: a cost-aware route (which bends gently down the middle) is pinned at its turns no closer
#: together than COST_MIN_GAP m, and on its legs at most COST_MAX_GAP m apart: the cost's optimum
#: is smooth, and close pins would make the spline wiggle
COST_MIN_GAP = 0.3
COST_MAX_GAP = 1.0
#: a seed on a grid route's chain of cells (chain_route_points) keeps every CHAIN_EVERY-th cell of
#: its straight runs (and every cell at and beside its turns)
CHAIN_EVERY = 2
#: a plain map's seed is taken from the chain of cells instead when the usual one's curve surely
#: violates the margin along more than CHAIN_SEED_ABOVE of it and the chain's along under a
#: quarter of that (in 1-cell corridors the usual seed cut every corner: 3-10 % of its curve,
#: the chain's none). 0: anywhere (1 % before: 1-cell doors cut along 0.4-0.9 % of the curve
#: failed 3 attempts; interleaved A/B, 5 s limit, 60 pairs of 8room_000, random512-20-0,
#: 32room_000 and maze512-4-0: 50/60 -> 60/60, time x0.67, median length the same)
CHAIN_SEED_ABOVE = 0.0
#: a chain seed is then pulled taut (tighten_chain): TIGHTEN_ITERATIONS rounds in which each point
#: moves half (else a quarter) of the way to the middle of its neighbours where it keeps a room
#: beyond the margin (maze512-1-0, pairs 3 and 5: the chain's curve 1.17 x the any-angle length,
#: the taut chain's polyline 1.05 x; the rounds settle in 5-10); first with the room of
#: TIGHTEN_ROOM_CELLS[0], then on from there with each smaller one while the seed's curve keeps
#: the margin (0.1, 0.05, 0.03 against 0.1 alone: interleaved A/B, 5 s limit, 9 pairs of
#: maze512-1-0, random512-40-0 and 8room_000: time x0.87, median length -0.26 %)
TIGHTEN_ITERATIONS = 20
TIGHTEN_ROOM_CELLS = (0.1, 0.05, 0.03)
#: ratio of neighbouring gaps between the points graded along a grid route's legs
GRADE = 2.5
#: how far (in cells) grid-route seed points may move to clear the obstacles
PUSH_ROOM_CELLS = 0.3
#: the moves tried: PUSH_DIRECTIONS directions at these fractions of the room
PUSH_DIRECTIONS = 16
PUSH_RINGS = (0.5, 1.0)
#: clearance (m) a move must gain per metre moved to be taken
PUSH_MOVE_COST = 0.1


def middle_points_for(route) -> int:
    """
    N for a :class:`~mpa_planner.core.route.Route`.

    ``POINTS_PER_TURN`` a turn of its simplification, plus ``EXTRA_POINTS``, within
    [``MIN_MIDDLE_POINTS``, ``MAX_MIDDLE_POINTS``].
    """
    turns = len(route.corners) - 2
    return int(
        min(MAX_MIDDLE_POINTS, max(MIN_MIDDLE_POINTS, POINTS_PER_TURN * turns + EXTRA_POINTS))
    )


def route_points(path: np.ndarray, num_middle_points: int) -> np.ndarray:
    """Return ``(2N,)`` points at arc-length fractions ``k / (N + 1)`` of a polyline ``(K, 2)``."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    f = np.linspace(0.0, s[-1], num_middle_points + 2)[1:-1]
    return np.column_stack([np.interp(f, s, path[:, 0]), np.interp(f, s, path[:, 1])]).ravel()


def corner_points(route, num_middle_points: int) -> np.ndarray | None:
    """
    ``(2N,)``.

    Every turn of the simplified route a point, the others spread over its legs in proportion to
    their lengths (largest remainders); None when there are more turns than points.
    """
    pts = route.corners
    turns = len(pts) - 2
    extra = num_middle_points - turns
    if extra < 0:
        return None
    legs = np.hypot(*np.diff(pts, axis=0).T)
    share = extra * legs / legs.sum()
    k = np.floor(share).astype(int)
    k[np.argsort(share - k)[::-1][: extra - k.sum()]] += 1
    out = []
    for i, n in enumerate(k):
        a, b = pts[i], pts[i + 1]
        out.append(a + (np.arange(1, n + 1) / (n + 1))[:, None] * (b - a))
        if i < len(k) - 1:
            out.append(b[None, :])
    return np.vstack(out).ravel()


def cost_route_points(route, scale: float = 1.0, max_points: int = MAX_MIDDLE_POINTS):
    """
    ``(2N,)`` points that pin a chord-length spline to a cost-aware grid route.

    The turns of its simplification, dropping any closer than ``scale * COST_MIN_GAP`` m to the
    last one kept (or to the goal), and points on every longer leg at most ``scale *
    COST_MAX_GAP`` apart; at most ``max_points`` (the gaps grow until they fit).
    """
    pts = np.asarray(route.corners, float)
    while True:
        lo, hi = scale * COST_MIN_GAP, scale * COST_MAX_GAP
        kept = [pts[0]]
        for p in pts[1:-1]:
            if np.hypot(*(p - kept[-1])) >= lo and np.hypot(*(pts[-1] - p)) >= lo:
                kept.append(p)
        kept.append(pts[-1])
        out = []
        for a, b in zip(kept[:-1], kept[1:]):
            n = int(np.ceil(np.hypot(*(b - a)) / hi))
            out.append(a + (b - a) * (np.arange(1, max(n, 1)) / max(n, 1))[:, None])
            out.append(b[None, :])
        mid = np.vstack(out)[:-1]
        if len(mid) <= max_points or len(mid) == 0:
            break
        scale *= 1.5
    if len(mid) == 0:  # start and goal close together: one point between them
        mid = 0.5 * (pts[:1] + pts[-1:])
    return mid.ravel()


def grid_route_points(
    scene, route, margin: float, flank_cells: float = FLANK_CELLS,
    max_points: int = MAX_MIDDLE_POINTS,
) -> np.ndarray:
    """
    ``(2N,)`` points that pin a chord-length spline to a grid route (N follows from the route).

    Every turn of its simplification, moved outwards by up to ``PUSH_ROOM_CELLS`` cells where there
    is room; on every leg, points graded from both ends (``flank_cells`` cells from the end, then
    ``GRADE`` times farther each, up to the leg's middle) so that neighbouring gaps differ by at
    most ``GRADE``; and a point where a leg grazes an obstacle, moved away from it. At most
    ``max_points`` (the grading coarsens until they fit).
    """
    pts = route.corners
    legs = np.hypot(*np.diff(pts, axis=0).T)
    res = route.resolution
    room = PUSH_ROOM_CELLS * res
    flank = flank_cells * res
    graze = _grazing(scene, pts, margin, res, flank)
    while True:
        fracs = []
        for L, gz in zip(legs, graze):
            d = flank * GRADE ** np.arange(64)
            d = d[d < 0.5 * L - 0.5 * flank]
            f = np.r_[d / L, 1.0 - d / L]
            if len(f) == 0 and L > 2.0 * flank:
                f = np.array([0.5])
            fg = [g for g in gz if np.all(np.abs(f - g) * L > flank)]
            fracs.append((np.sort(np.r_[f, fg]), np.array(fg)))
        n = len(pts) - 2 + sum(len(f) for f, _ in fracs)
        if n <= max_points or flank > legs.sum():
            break
        flank *= GRADE
    u = _units(np.diff(pts, axis=0))  # each leg's direction
    legs_pts, at = [], []
    for i, (f, fg) in enumerate(fracs):
        a, b = pts[i], pts[i + 1]
        legs_pts.append(a + f[:, None] * (b - a))
        j = np.flatnonzero(np.isin(f, fg))
        at.append(np.column_stack([np.full(len(j), i), j]))
    at = np.vstack(at)
    if len(at):  # the grazing points, each moved across its leg, either way
        normals = np.column_stack([-u[at[:, 0], 1], u[at[:, 0], 0]])
        moved = _push(scene, np.array([legs_pts[i][j] for i, j in at]), normals, margin, room,
                      both=True)
        for (i, j), q in zip(at, moved):
            legs_pts[i][j] = q
    turns = _push(scene, pts[1:-1], _units(u[:-1] - u[1:]), margin, room)  # outwards
    out = []
    for i, leg in enumerate(legs_pts):
        out.append(leg)
        if i < len(legs_pts) - 1:
            out.append(turns[i:i + 1])
    x = np.vstack(out)
    if len(x) < MIN_MIDDLE_POINTS:  # a short route: the paper's N
        return route_points(np.vstack([scene.start, x, scene.goal]), MIN_MIDDLE_POINTS)
    return x[:max_points].ravel()


def _units(v):
    """Return the unit vectors ``(K, 2)`` of ``v`` ``(K, 2)`` (0 for a zero vector)."""
    n = np.hypot(v[:, 0], v[:, 1])
    return np.divide(v, n[:, None], out=np.zeros(v.shape), where=n[:, None] > 0)


def _grazing(scene, pts, margin, res, flank) -> list:
    """
    Return, for each leg ``pts[k] -> pts[k + 1]``, the fractions of it where it grazes an obstacle.

    Where it passes within ``PUSH_ROOM_CELLS`` cells of the margin to an obstacle: the least clear
    sample (every half cell) of each run of such samples, more than ``flank`` (m) from both ends.
    Every leg's samples in one call.
    """
    d = np.diff(pts, axis=0)
    L = np.hypot(d[:, 0], d[:, 1])
    n = np.maximum(2, np.ceil(2.0 * L / res).astype(np.intp) + 1)
    starts = np.concatenate([[0], np.cumsum(n)[:-1]])
    seg = np.repeat(np.arange(len(L)), n)
    f = (np.arange(n.sum()) - starts[seg]) * (1.0 / (n - 1))[seg]
    f[starts + n - 1] = 1.0  # (as np.linspace: the end exactly)
    clr = clearance_estimate(scene, pts[:-1].take(seg, axis=0) + f[:, None] * d[seg])
    low = clr < margin + PUSH_ROOM_CELLS * res
    low[starts] = low[starts + n - 1] = False  # the ends are turns
    out = [[] for _ in L]
    idx = np.flatnonzero(low)
    if not len(idx):
        return out
    run = np.cumsum(np.r_[True, np.diff(idx) > 1])  # runs of low samples (never across legs)
    order = np.lexsort((clr[idx], run))  # each run's least clear first (then the earliest)
    j = idx[order][np.r_[True, np.diff(run[order]) > 0]]
    for k, fj in zip(seg[j].tolist(), f[j].tolist()):
        if flank < fj * L[k] < L[k] - flank:
            out[k].append(fj)
    return out


def _push(scene, p, direction, margin, room, both=False):
    """
    Return points ``p`` ``(K, 2)`` each moved along its ``direction`` (or against it, ``both``).

    By the largest of ``room``, ``room / 2``, ``room / 4`` that gains clearance, else not moved.
    """
    steps = np.array([1.0, 0.5, 0.25]) * room
    dirs = [direction, -direction] if both else [direction]
    cand = np.stack([p] + [p + s * d for d in dirs for s in steps], axis=1)  # (K, C, 2)
    clr = clearance_estimate(scene, cand.reshape(-1, 2)).reshape(cand.shape[:2])
    c = cand.shape[1]
    best = np.argmax(np.minimum(clr, margin + room) + 1e-9 * np.arange(c)[::-1], axis=1)
    return cand[np.arange(len(p)), best]


def clearance_estimate(scene, pts: np.ndarray) -> np.ndarray:
    """
    Return a lower bound ``(P,)`` of the clearance of points ``(P, 2)``.

    To the map's squares (from its lattice clearance) and, within their 8 nearest, the circles.
    """
    out = np.full(len(pts), np.inf)
    circles = scene.obstacle_array
    if len(circles):
        from scipy.spatial import cKDTree

        k = min(8, len(circles))
        d, i = cKDTree(circles[:, :2]).query(pts, k=k)
        d, i = d.reshape(len(pts), k), i.reshape(len(pts), k)
        out = np.min(d - circles[i, 2], axis=1)
    if scene.grid is not None:
        out = np.minimum(out, scene.grid.clearance_bounds(pts)[0])
    return out


def push_clear(scene, x: np.ndarray, margin: float, room: float) -> np.ndarray:
    """
    Return middle points ``(2N,)`` moved (by at most ``room``) to keep ``margin + room``.

    If they can, else as much as they can: a taut route touches the inflated obstacles at its
    turns, and a spline through points there would graze them.
    """
    pts = x.reshape(-1, 2)
    ang = np.linspace(0.0, 2.0 * np.pi, PUSH_DIRECTIONS, endpoint=False)
    rings = [np.zeros((1, 2))] + [
        f * room * np.column_stack([np.cos(ang), np.sin(ang)]) for f in PUSH_RINGS
    ]
    offs = np.vstack(rings)  # (1 + rings x directions, 2)
    cand = pts[:, None, :] + offs[None, :, :]
    clr = clearance_estimate(scene, cand.reshape(-1, 2)).reshape(cand.shape[:2])
    score = np.minimum(clr, margin + room) - PUSH_MOVE_COST * np.hypot(*offs.T)[None, :]
    best = np.argmax(score, axis=1)
    return cand[np.arange(len(pts)), best].ravel()


def seed_points(scene, route, num_middle_points: int, margin: float) -> list[np.ndarray]:
    """
    Candidate middle points ``(2N,)`` on a route.

    Equal arc-length fractions, and (when N allows) the turns placement; on a grid route both moved
    clear of the obstacles where there is room. The last one is the preferred one (its chord
    lengths give :func:`chord_parameters`).
    """
    if route.on_grid:
        x = grid_route_points(scene, route, margin)
        if len(x) == 2 * num_middle_points:
            return [x]
        return [
            push_clear(
                scene,
                route_points(route.path, num_middle_points),
                margin,
                PUSH_ROOM_CELLS * route.resolution,
            )
        ]
    starts = [route_points(route.path, num_middle_points)]
    corner = corner_points(route, num_middle_points)
    if corner is not None:
        starts.append(corner)
    return [
        np.clip(
            x0, np.tile(scene.lower, num_middle_points), np.tile(scene.upper, num_middle_points)
        )
        for x0 in starts
    ]


def chain_route_points(route, every: int = CHAIN_EVERY) -> np.ndarray | None:
    """
    ``(2N,)`` points on a grid route's chain of cell centres: a seed that keeps to the cells.

    The chain's cells at its turns and beside them, every ``every``-th on its straight runs, and
    points on every step longer than a cell (the joins to start and goal) at most a cell apart;
    none within half a cell of start or goal. Through cell centres a cubic spline stays inside
    the chain's cells where a corridor is a cell or two wide, where the points of
    :func:`grid_route_points` (turns of the taut route, which touch the margin) make it cut the
    corners. None when the route has no chain.
    """
    if route.chain is None or not len(route.chain):
        return None
    res = route.resolution
    a, b = route.path[0], route.path[-1]
    c = np.asarray(route.chain, float)
    c = c[(np.hypot(*(c - a).T) > 0.5 * res) & (np.hypot(*(c - b).T) > 0.5 * res)]
    c = np.vstack([a, c, b])
    steps = np.hypot(*np.diff(c, axis=0).T)
    parts = [c[:1]]
    for p, q, length in zip(c[:-1], c[1:], steps):
        n = int(np.ceil(length / res - 0.5))  # (a diagonal step is not split)
        if n > 1:
            parts.append(p + (q - p) * (np.arange(1, n) / n)[:, None])
        parts.append(q[None, :])
    c = np.vstack(parts)[1:-1]
    if len(c) < 3:
        return c.ravel() if len(c) else None
    d = np.diff(c, axis=0)
    turn = np.r_[False, np.any(np.abs(d[1:] - d[:-1]) > 1e-9 * res, axis=1), False]
    keep = turn | np.r_[turn[1:], False] | np.r_[False, turn[:-1]]
    keep |= np.arange(len(c)) % max(int(every), 1) == 0
    keep[[0, -1]] = True
    return c[keep].ravel()


def _seed_curve(scene, x: np.ndarray, spacing: float) -> np.ndarray:
    """
    Return samples ``(S,)`` complex of a seed's curve, every ``spacing`` m of its polyline.

    The chord-length spline through start, ``x`` ``(2N,)`` and goal.
    """
    pts = np.vstack([scene.start, x.reshape(-1, 2), scene.goal])
    knots = pts[:, 0] + 1j * pts[:, 1]
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    return whole_spline(chord_parameters(scene, x), knots)(
        np.linspace(0.0, 1.0, max(2, int(np.ceil(length / spacing)) + 1)))


def seed_shortfall(scene, x: np.ndarray, margin: float, spacing: float) -> float:
    """
    Return the share of a seed's curve that surely comes closer than ``margin`` to the map.

    The chord-length spline through start, ``x`` ``(2N,)`` and goal, sampled every ``spacing`` m
    of its points' polyline; a sample counts when even the map's upper bound on its clearance
    (:meth:`~mpa_planner.core.grid.OccupancyMap.clearance_bounds`) is below ``margin``.
    """
    z = _seed_curve(scene, x, spacing)
    _, hi = scene.grid.clearance_bounds(np.column_stack([z.real, z.imag]))
    return float(np.mean(hi < margin))


def tighten_chain(scene, x: np.ndarray, margin: float, room: float,
                  iterations: int | None = None) -> np.ndarray:
    """
    Return the middle points ``x`` ``(2N,)`` of a chain seed pulled taut between start and goal.

    Each round every point moves half (else a quarter) of the way to the middle of its two
    neighbours where its exact distance to the map's occupied cells
    (:meth:`~mpa_planner.core.grid.OccupancyMap.near_clearance`) stays at least ``margin +
    room`` (m), or at least what it had where it had less, and so do the points half-way to
    its neighbours; else it stays. ``iterations``: rounds (None: TIGHTEN_ITERATIONS). A chain
    through cell centres pays for every corner of a winding corridor (its points sit in the
    middle of each turning cell); pulled taut it cuts them as far as the room allows.
    """
    grid = scene.grid
    iterations = TIGHTEN_ITERATIONS if iterations is None else iterations
    reach = max(1, int(np.ceil((margin + room) / grid.resolution)))
    p = np.vstack([scene.start, np.asarray(x, float).reshape(-1, 2), scene.goal])
    need = margin + room

    def least(c, before, after):  # the point's and its two half-way points' clearance
        q = np.concatenate([c, 0.5 * (c + before), 0.5 * (c + after)])
        return grid.near_clearance(q, reach).reshape(3, -1).min(axis=0)

    cur = p[1:-1]  # (a view: the round's moves are p's)
    here = np.minimum(least(cur, p[:-2], p[2:]), need)
    # a point that did not move in a round, nor its neighbours, would be refused again: only
    # the others are tried (the same result, at the cost of the chain's moving part)
    active = np.arange(len(cur))
    for _ in range(iterations):
        if not len(active):
            break
        before, after = p[active], p[active + 2]
        mid = 0.5 * (before + after)
        c_act, h_act = cur[active], here[active]
        moved = np.zeros(len(active), dtype=bool)
        for step in (0.5, 0.25):
            cand = c_act + step * (mid - c_act)
            c = least(cand, before, after)
            ok = c >= h_act
            c_act = np.where(ok[:, None], cand, c_act)
            h_act = np.where(ok, np.minimum(c, need), h_act)
            moved |= ok
        cur[active], here[active] = c_act, h_act
        near = np.zeros(len(cur) + 2, dtype=bool)  # a moved point and its two neighbours
        for k in (0, 1, 2):
            near[active[moved] + k] = True
        active = np.flatnonzero(near[1:-1])
    return cur.ravel().copy()


def seed_clearance(scene, x: np.ndarray, spacing: float, reach: int = 2) -> float:
    """
    Return the least exact clearance (m) of a seed's curve to the map's occupied cells.

    The chord-length spline through start, ``x`` ``(2N,)`` and goal, sampled every ``spacing``
    m of its points' polyline; capped at ``reach`` cells
    (:meth:`~mpa_planner.core.grid.OccupancyMap.near_clearance`).
    """
    z = _seed_curve(scene, x, spacing)
    return float(scene.grid.near_clearance(np.column_stack([z.real, z.imag]), reach).min())


def chord_parameters(scene, x: np.ndarray) -> np.ndarray:
    """
    Return knot parameters ``(N + 2,)`` from 0 to 1 in proportion to the chord lengths.

    Chords of ``[start, x, goal]``: the knots of a spline that follows a route with long legs and
    tight turns without overshooting.
    """
    pts = np.vstack([scene.start, x.reshape(-1, 2), scene.goal])
    seg = np.hypot(*np.diff(pts, axis=0).T)
    seg = np.maximum(seg, 1e-9 * max(seg.sum(), 1e-300))
    t = np.r_[0.0, np.cumsum(seg)] / seg.sum()
    t[-1] = 1.0
    return t


def route_guess(
    cost,
    starts: list,
    rng: np.random.Generator,
    *,
    refine_iterations: int = SEED_REFINE_ITERATIONS,
    stall_iterations: int | None = None,
    stall_tol: float = 1e-4,
) -> np.ndarray:
    """
    Return the best of the candidate middle points ``starts`` (each ``(2N,)``), refined briefly.

    Measured by ``cost`` (a PathCost); ``stall_iterations``, ``stall_tol``: the refinement ends
    early without progress (see :func:`~mpa_planner.core.refine.refine_population`).
    """
    x = np.clip(np.array(starts), cost.lower, cost.upper)
    if refine_iterations:
        return refine_population(
            cost, x, rng, iterations=refine_iterations, sigma0=SEED_REFINE_SIGMA,
            stall_iterations=stall_iterations, stall_tol=stall_tol,
        ).x
    return x[int(np.argmin(cost(x)))]
