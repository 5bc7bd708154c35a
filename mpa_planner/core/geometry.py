"""
Exact clearances of polylines and cubic spline paths to circles.

Clearance is the signed distance to the nearest obstacle edge:
``min_j (dist(curve, centre_j) - r_j)``; negative means the curve enters an
obstacle. Points are complex numbers ``x + 1j*y``.

The spline clearance is certified: on a parameter interval ``[a, b]`` of one
cubic piece the curve stays within ``(b - a)^2 / 8 * max|c''|`` of its chord
(linear-interpolation error bound; ``c''`` is linear on a piece, so its norm
peaks at an end). Distance to the chord minus that bound is a lower bound,
the curve at the chord's closest point an upper bound; intervals that cannot
hold the minimum are pruned and the rest halved until the two bounds meet
within ``tol``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "spline_extent",
    "segment_distances",
    "polyline_clearance",
    "Clearance",
    "spline_clearance",
    "piece_coefficients",
    "cubic_at",
    "segment_box_distances",
    "box_signed",
]


def segment_distances(a: np.ndarray, b: np.ndarray, o: np.ndarray):
    """
    Distance from points ``o`` to segments ``[a, b]`` (broadcast complex arrays).

    Returns ``(distance, tau)``: ``tau`` in [0, 1] locates the closest point ``a + tau (b - a)``.
    """
    e = b - a
    w = o - a
    ee = e.real * e.real + e.imag * e.imag
    dot = w.real * e.real + w.imag * e.imag
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(ee > 0, dot / np.where(ee > 0, ee, 1.0), 0.0)
    tau = np.clip(tau, 0.0, 1.0)
    return np.abs(w - tau * e), tau


class _Circles:
    """Circles ``(K, 3)`` as a kind of obstacle: signed distances of points and segments."""

    def __init__(self, obs: np.ndarray):
        self.obs = obs
        self.centres = obs[:, 0] + 1j * obs[:, 1]
        self.outer = self.inner = obs[:, 2]  # every point within / a point of the edge within

    def take(self, index):
        return _Circles(self.obs[index])

    def tree(self):
        """Return a k-d tree of the centres."""
        return cKDTree(self.obs[:, :2])

    def point(self, z, k):
        return np.abs(z - self.centres[k]) - self.obs[k, 2]

    def segment(self, a, b, k):
        d, _ = segment_distances(a, b, self.centres[k])
        return d - self.obs[k, 2]


class _Squares(_Circles):
    """
    Axis-aligned squares ``(K, 3)`` (cx, cy, half side): exact signed distances.

    ``grid``: the :class:`~mpa_planner.core.grid.OccupancyMap` whose exposed squares they are (or
    None): its k-d tree is reused and its clearance lattice bounds which parts of a path can
    hold the minimum.
    """

    def __init__(self, sq: np.ndarray, grid=None):
        self.obs = sq
        self.centres = sq[:, 0] + 1j * sq[:, 1]
        self.outer = np.sqrt(2.0) * sq[:, 2]
        self.inner = sq[:, 2]
        self.grid = grid

    def tree(self):
        if self.grid is not None:
            return self.grid.square_tree()
        return super().tree()

    def can_hold_minimum(self, on_curve, mid, reach):
        """
        Return which pieces ``(P,)`` (within ``reach`` of ``mid``) may hold the least clearance.

        ``(may, lower)``: ``lower`` ``(P,)`` a lower bound of each piece's clearance from the
        lattice; ``on_curve``: points of the path, whose least clearance is at most their least
        upper bound, and a piece whose lower bound exceeds that cannot hold it (all may without
        the grid, lower -inf). A piece that enters a square always may (its lower bound is <= 0).
        """
        if self.grid is None:
            return np.ones(len(mid), dtype=bool), np.full(len(mid), -np.inf)
        _, hi = self.grid.clearance_bounds(np.column_stack([on_curve.real, on_curve.imag]))
        lo, _ = self.grid.clearance_bounds(np.column_stack([mid.real, mid.imag]))
        lower = lo - reach
        return lower <= float(hi.min()), lower

    def take(self, index):
        return _Squares(self.obs[index])

    def point(self, z, k):
        return box_signed(z - self.centres[k], self.obs[k, 2])

    def segment(self, a, b, k):
        return segment_box_distances(a - self.centres[k], b - self.centres[k], self.obs[k, 2])


def box_signed(w, h):
    """
    Return the signed distance (negative inside) of points ``w`` to axis-aligned squares.

    ``w`` complex, relative to the square's centre; half side ``h`` (broadcast). The one box
    distance (``scene.box_distance`` takes squares ``(K, 3)``).
    """
    dx = np.abs(w.real) - h
    dy = np.abs(w.imag) - h
    out = np.hypot(np.maximum(dx, 0.0), np.maximum(dy, 0.0))
    return np.where((dx < 0) & (dy < 0), np.maximum(dx, dy), out)


def segment_box_distances(a, b, h):
    """
    Return the exact signed distance from segments ``[a, b]`` to axis-aligned squares.

    ``a``, ``b`` complex, relative to the square's centre; half side ``h`` (broadcast): the
    distance when apart, minus the largest depth reached inside when the segment enters the square.
    """
    a, b, h = np.broadcast_arrays(
        np.asarray(a, complex), np.asarray(b, complex), np.asarray(h, float)
    )
    e = b - a
    da, db = box_signed(a, h), box_signed(b, h)
    best = np.minimum(da, db)
    for corner in (1 + 1j, 1 - 1j, -1 + 1j, -1 - 1j):
        d, _ = segment_distances(a, b, corner * h)
        best = np.minimum(best, d)
    ax, ay, ex, ey = a.real, a.imag, e.real, e.imag
    overlap = (
        (np.minimum(ax, ax + ex) <= h)
        & (np.maximum(ax, ax + ex) >= -h)
        & (np.minimum(ay, ay + ey) <= h)
        & (np.maximum(ay, ay + ey) >= -h)
        & (np.abs(ex * ay - ey * ax) <= h * (np.abs(ex) + np.abs(ey)))
    )
    meets = overlap | (da <= 0) | (db <= 0)
    if not meets.any():
        return best
    # depth min(h - |x|, h - |y|) is concave and piecewise linear along the segment: its largest
    # value is at an end or where x = 0, y = 0 or |x| = |y|
    depth = np.maximum(-da, -db)
    with np.errstate(divide="ignore", invalid="ignore"):
        for num, den in ((-ax, ex), (-ay, ey), (ay - ax, ex - ey), (-(ax + ay), ex + ey)):
            t = np.clip(np.where(den != 0, num / np.where(den != 0, den, 1.0), 0.0), 0.0, 1.0)
            x, y = ax + t * ex, ay + t * ey
            depth = np.maximum(depth, np.minimum(h - np.abs(x), h - np.abs(y)))
    return np.where(meets, -np.maximum(depth, 0.0), best)


#: above this many candidate obstacles, the first pass of the clearance search uses a k-d tree
TREE_FIRST_PASS = 256


def _kinds(obstacles, squares, grid=None):
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    sq = np.zeros((0, 3)) if squares is None else np.asarray(squares, dtype=float).reshape(-1, 3)
    own = grid is not None and squares is grid.exposed_squares()  # else the grid says nothing
    return [k for k in (_Circles(obs), _Squares(sq, grid if own else None)) if len(k.obs)]


def candidate_obstacles(
    points: np.ndarray, reach: float, obstacles: np.ndarray, dense_below: int = 64, kind=None
):
    """
    Return the indices of the obstacles ``(K, 3)`` that can come within ``max(U, 0)`` of a curve.

    Every point of the curve lies within ``reach`` of one of the points ``(S,)`` complex (each
    on the curve); ``reach`` is a scalar or ``(S,)`` (each point's own: a piece of the curve
    that swings wide widens only its own points' search). None stands for all obstacles.

    ``U`` is an upper bound of the curve's clearance from the points (nearest centre
    by a k-d tree, minus the obstacle's inner radius), so the kept obstacles hold the
    minimum and every obstacle the curve enters. An obstacle can come within ``c`` of
    the curve near a point only with its centre within ``c + outer_max + reach`` of it. Below
    ``dense_below`` obstacles all are kept. ``kind``: circles (default) or squares.
    """
    kind = kind or _Circles(np.asarray(obstacles, dtype=float).reshape(-1, 3))
    pts = np.asarray(points).ravel()
    if len(kind.obs) <= dense_below or not len(pts):
        return None
    xy = np.column_stack([pts.real, pts.imag])
    tree = kind.tree()
    d, i = tree.query(xy)
    upper = float(np.min(d - kind.inner[i]))
    radius = max(upper, 0.0) + float(kind.outer.max()) + np.broadcast_to(reach, pts.shape)
    lists = tree.query_ball_point(xy, radius)
    lens = np.fromiter(map(len, lists), dtype=np.intp, count=len(lists))
    return np.unique(np.fromiter(itertools.chain.from_iterable(lists), dtype=np.intp,
                                 count=int(lens.sum())))


def polyline_clearance(
    points: np.ndarray, obstacles: np.ndarray, chunk: int = 1 << 20, squares=None, grid=None
):
    """
    Return the exact clearance of the polyline through ``points`` ``(S,)`` complex.

    Obstacles: circles ``(K, 3)`` and squares ``(Q, 3)`` (cx, cy, half side), if given.
    ``grid``: the :class:`~mpa_planner.core.grid.OccupancyMap` whose ``exposed_squares()`` are
    ``squares`` (the same array), if any: its clearance lattice skips the segments that cannot
    hold the minimum (same clearance, found faster).

    Returns ``(clearance, per_segment)``: the minimum over segments and
    obstacles of the signed distance (``inf`` without obstacles) and the per-segment
    clearances ``(S - 1,)``, exact where negative or the minimum (above about
    64 obstacles only those that can matter are checked, see
    :func:`candidate_obstacles`; elsewhere a segment's value may be larger; with ``grid``, a
    segment skipped gets a lower bound of its distance to the squares, above the minimum).
    """
    pts = np.asarray(points)
    nseg = max(len(pts) - 1, 1)
    a = pts[:-1] if len(pts) > 1 else pts
    b = pts[1:] if len(pts) > 1 else pts
    per_seg = np.full(nseg, np.inf)
    for kind in _kinds(obstacles, squares, grid):
        rows = np.arange(nseg)
        if isinstance(kind, _Squares) and kind.grid is not None:
            may, lower = kind.can_hold_minimum(pts, 0.5 * (a + b), 0.5 * np.abs(b - a))
            rows = np.flatnonzero(may)
            per_seg[~may] = np.minimum(per_seg[~may], lower[~may])
        ka, kb = a[rows], b[rows]
        if len(rows) > 1 and len(kind.obs) > TREE_FIRST_PASS:
            # each segment against the obstacles near it (a k-d tree), not all near the path
            ii, kk = _segment_pairs(kind, ka, kb)
            seg_min = np.full(len(rows), np.inf)  # (none near: farther than the minimum)
            np.minimum.at(seg_min, ii, kind.segment(ka[ii], kb[ii], kk))
            per_seg[rows] = np.minimum(per_seg[rows], seg_min)
            continue
        if len(rows) > 1:
            half = 0.5 * np.abs(kb - ka)
            near = candidate_obstacles(
                np.concatenate([ka, kb]), np.concatenate([half, half]), None, kind=kind
            )  # within half its segment of an end
            if near is not None:
                kind = kind.take(near)
        step = max(1, chunk // max(len(rows), 1))
        for k0 in range(0, len(kind.obs), step):
            k = np.arange(k0, min(k0 + step, len(kind.obs)))
            d = kind.segment(ka[:, None], kb[:, None], k[None, :])
            per_seg[rows] = np.minimum(per_seg[rows], np.min(d, axis=1))
    return float(per_seg.min()), per_seg


def spline_extent(coef: np.ndarray, breaks: np.ndarray):
    """
    Exact bounding box ``((xmin, xmax), (ymin, ymax))`` of a piecewise-cubic path.

    Extremes of each cubic coordinate lie at a piece's ends or where its derivative
    ``3 c3 u^2 + 2 c2 u + c1`` vanishes inside the piece.
    """
    widths = np.diff(breaks)
    out = []
    for comp in (np.real, np.imag):
        c3, c2, c1, c0 = (comp(coef[k]) for k in range(4))
        cand = [np.zeros_like(widths), widths]
        a, b, c = 3 * c3, 2 * c2, c1
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            for r in ((-b + sq) / (2 * a), (-b - sq) / (2 * a), -c / np.where(b != 0, b, np.nan)):
                ok = np.isfinite(r) & (r > 0) & (r < widths)
                cand.append(np.where(ok, r, 0.0))
        u = np.stack(cand)  # (5, P)
        v = cubic_at(comp(coef), slice(None), u)
        out.append((float(v.min()), float(v.max())))
    return tuple(out)


def piece_coefficients(basis, knots: np.ndarray) -> np.ndarray:
    """Return the power-basis coefficients ``(4, P)`` of the path through ``knots`` ``(K,)``."""
    return np.tensordot(basis.coefficients, knots, axes=([2], [0]))


@dataclass(frozen=True)
class Clearance:
    """
    Certified clearance: ``lower <= true minimum <= upper``, ``upper - lower <= tol``.

    ``t`` is the path parameter (0..1) of the closest approach and ``obstacle``
    the index of the obstacle there (-1 without obstacles).
    """

    lower: float
    upper: float
    t: float
    obstacle: int


def cubic_at(coef: np.ndarray, piece, u: np.ndarray) -> np.ndarray:
    """
    Return cubic pieces at local parameters ``u`` (Horner's rule), the one evaluation of a path.

    ``coef`` ``(4, P)`` power-basis coefficients (highest first, real or complex), ``piece`` the
    pieces' indices (or a slice) broadcast with ``u``.
    """
    c3, c2, c1, c0 = coef[:, piece]
    return ((c3 * u + c2) * u + c1) * u + c0


def _eval(coef, piece, u):
    z = cubic_at(coef, piece, u)
    acc = np.abs(6.0 * coef[0, piece] * u + 2.0 * coef[1, piece])
    return z, acc


def spline_clearance(
    coef: np.ndarray,
    breaks: np.ndarray,
    obstacles: np.ndarray,
    tol: float = 1e-9,
    initial: int = 32,
    max_iter: int = 80,
    squares=None,
    grid=None,
) -> Clearance:
    """
    Certified clearance of a piecewise-cubic path to circles ``(K, 3)`` and squares ``(Q, 3)``.

    ``coef`` ``(4, P)`` complex power-basis coefficients per piece in the local
    variable ``u = t - breaks[p]``; ``breaks`` ``(P + 1,)``. ``Clearance.obstacle``
    indexes the circles, then the squares (``K + q``). ``grid``: as in
    :func:`polyline_clearance` (the intervals that cannot hold the minimum are dropped at once).
    """
    best = Clearance(np.inf, np.inf, 0.0, -1)
    offset = 0
    for kind in _kinds(obstacles, squares, grid):
        c = _kind_clearance(coef, breaks, kind, tol, initial, max_iter)
        if c.upper < best.upper:
            best = Clearance(min(c.lower, best.lower), c.upper, c.t, c.obstacle + offset)
        else:
            best = Clearance(min(c.lower, best.lower), best.upper, best.t, best.obstacle)
        offset = len(np.asarray(obstacles).reshape(-1, 3))
    return best


def _tree_first_pass(kind, za, zb, mid, reach):
    """
    Return the (interval, obstacle) pairs of the first pass, and its upper bound, by a k-d tree.

    The upper bound is the least exact distance of the intervals' ends to their nearest
    obstacles (by centre): a distance the curve reaches. The pairs are those whose disc test
    ``|mid - c| - outer - reach <= upper`` passes, found by a ball query of that radius.
    """
    from scipy.spatial import cKDTree

    centres = np.column_stack([kind.centres.real, kind.centres.imag])
    tree = cKDTree(centres)
    ends = np.concatenate([za, zb])
    _, nn = tree.query(np.column_stack([ends.real, ends.imag]), k=min(8, len(kind.obs)))
    nn = np.asarray(nn).reshape(len(ends), -1)
    upper0 = float(np.min(kind.point(ends[:, None], nn)))
    radius = reach + upper0 + float(kind.outer.max())
    lists = tree.query_ball_point(np.column_stack([mid.real, mid.imag]), radius)
    lens = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
    ii = np.repeat(np.arange(len(mid)), lens)
    kk = np.fromiter((j for x in lists for j in x), dtype=np.intp, count=int(lens.sum()))
    ok = np.abs(mid[ii] - kind.centres[kk]) - kind.outer[kk] - reach[ii] <= upper0
    return ii[ok], kk[ok], upper0


def _segment_pairs(kind, a, b):
    """
    Return the (segment, obstacle) pairs ``(ii, kk)`` that can hold a segment's distance.

    Every obstacle within ``U`` of segment ``[a_i, b_i]`` is paired with it (``U >= 0`` at least
    the least distance of the ends to their nearest obstacles, a distance the polyline reaches):
    the minimum and every obstacle a segment enters are among the pairs. Work and memory grow
    with the segments and the obstacles near each.
    """
    ends = np.concatenate([a, b])
    pairs = _cell_pairs(kind, ends, 0.5 * (a + b), 0.5 * np.abs(b - a))
    if pairs is not None:  # a map's own squares, found by its cells
        return pairs
    tree = kind.tree()
    _, nn = tree.query(np.column_stack([ends.real, ends.imag]), k=min(8, len(kind.obs)))
    nn = np.asarray(nn).reshape(len(ends), -1)
    upper = max(float(np.min(kind.point(ends[:, None], nn))), 0.0)
    mid, half = 0.5 * (a + b), 0.5 * np.abs(b - a)
    outer = float(kind.outer.max())
    radius = upper + half + outer
    lists = tree.query_ball_point(np.column_stack([mid.real, mid.imag]), radius)
    lens = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
    ii = np.repeat(np.arange(len(mid)), lens)
    kk = np.fromiter((j for x in lists for j in x), dtype=np.intp, count=int(lens.sum()))
    return ii, kk


#: the clearance search stops refining (its bounds stay certified) past this many intervals
MAX_INTERVALS = 400_000


def _kind_clearance(coef, breaks, kind, tol, initial, max_iter) -> Clearance:
    """Branch and bound of :func:`spline_clearance` against one kind of obstacle."""
    piece, a, b, za, zb, mid, reach = _intervals(coef, breaks, kind, initial)
    pairs = _cell_pairs(kind, np.concatenate([za, zb]), mid, reach)
    if pairs is not None:  # a map's own squares, found by its cells
        ii, kk = pairs
        index, kk = np.unique(kk, return_inverse=True)
        return _branch_and_bound(coef, breaks, kind.take(index), index, piece[ii], a[ii], b[ii],
                                 kk.ravel(), tol, max_iter)
    # Many obstacles: only those that can hold the minimum (the ends lie on the curve,
    # every curve point within reach of an end + half its chord).
    within = reach + 0.5 * np.abs(zb - za)  # of either end, every point of its interval
    near = candidate_obstacles(
        np.concatenate([za, zb]), np.concatenate([within, within]), None, kind=kind
    )
    index = np.arange(len(kind.obs)) if near is None else near
    kind = kind.take(index)
    ii, kk = _first_pass(kind, za, zb, mid, reach)
    return _branch_and_bound(coef, breaks, kind, index, piece[ii], a[ii], b[ii], kk, tol,
                             max_iter)


def _intervals(coef, breaks, kind, initial):
    """
    Return the first intervals: ``initial`` a piece (on a map only those that may hold the min).

    ``(piece, a, b, za, zb, mid, reach)``: each interval's piece, its ends (local parameter) and
    their points, the chord's middle and how far from it the curve may be.
    """
    npieces = coef.shape[1]
    widths = np.diff(breaks)
    frac = np.linspace(0.0, 1.0, initial + 1)
    piece = np.repeat(np.arange(npieces), initial)
    a = (frac[:-1][None, :] * widths[:, None]).ravel()
    b = (frac[1:][None, :] * widths[:, None]).ravel()
    za, aa = _eval(coef, piece, a)
    zb, ab = _eval(coef, piece, b)
    dev = (b - a) ** 2 / 8.0 * np.maximum(aa, ab)
    mid = 0.5 * (za + zb)
    reach = 0.5 * np.abs(zb - za) + dev  # curve within this of mid
    if isinstance(kind, _Squares) and kind.grid is not None:
        keep = np.flatnonzero(kind.can_hold_minimum(np.concatenate([za, zb]), mid, reach)[0])
        piece, a, b, za, zb, mid, reach = (v[keep] for v in (piece, a, b, za, zb, mid, reach))
    return piece, a, b, za, zb, mid, reach


def _cell_pairs(kind, ends, mid, reach):
    """
    Return the (piece, square) pairs of pieces near a map's own squares, by its cells, or None.

    Pieces ``(P,)``: every point of piece ``i`` within ``reach[i]`` of ``mid[i]``; ``ends``
    points on the curve. The squares of ``kind.grid`` whose centre is within ``reach + U +
    outer`` of a piece's middle (the disc test of :func:`_tree_first_pass`), ``U`` the least
    distance of the ends to the occupied cells (an upper bound of the curve's clearance,
    :meth:`~mpa_planner.core.grid.OccupancyMap.near_clearance`): they hold the minimum and every
    square the curve enters. None without the grid, or where the radius reaches too far for the
    cells (the k-d tree then).
    """
    grid = getattr(kind, "grid", None)
    if grid is None or not len(mid):
        return None
    # the ends' distance to the occupied cells around them: on free ends their distance to the
    # squares; 0 inside a cell, where the curve has crossed a square's edge to get there
    upper = float(np.min(grid.near_clearance(np.column_stack([ends.real, ends.imag]), 1)))
    if upper >= grid.resolution:  # none of them near a square: the tree's search then
        return None
    radius = reach + upper + float(kind.outer.max())
    return grid.squares_near(np.column_stack([mid.real, mid.imag]), radius)


def _first_pass(kind, za, zb, mid, reach):
    """Return the (interval, obstacle) pairs a cheap disc test cannot rule out."""
    if len(kind.obs) <= TREE_FIRST_PASS:
        allk = np.arange(len(kind.obs))
        dmid = np.abs(mid[:, None] - kind.centres[None, :]) - kind.outer[None, :]
        upper0 = float(
            np.min(
                np.minimum(
                    kind.point(za[:, None], allk[None, :]), kind.point(zb[:, None], allk[None, :])
                )
            )
        )
        return np.nonzero(dmid - reach[:, None] <= upper0)
    ii, kk, _ = _tree_first_pass(kind, za, zb, mid, reach)
    return ii, kk


def _branch_and_bound(coef, breaks, kind, index, piece, a, b, k, tol, max_iter) -> Clearance:
    """Halve the (interval, obstacle) pairs whose lower bound may hold the minimum, to ``tol``."""
    best_upper, best_t, best_k = np.inf, 0.0, -1
    lower = -np.inf
    for _ in range(max_iter):
        za, aa = _eval(coef, piece, a)
        zb, ab = _eval(coef, piece, b)
        dev = (b - a) ** 2 / 8.0 * np.maximum(aa, ab)
        lb = kind.segment(za, zb, k) - dev
        # the chord point nearest the obstacle's centre, on the curve: an upper bound
        _, tau = segment_distances(za, zb, kind.centres[k])
        u = a + tau * (b - a)
        zu, _ = _eval(coef, piece, u)
        ub = kind.point(zu, k)
        j = int(np.argmin(ub))
        if ub[j] < best_upper:
            best_upper = float(ub[j])
            best_t = float(breaks[piece[j]] + u[j])
            best_k = int(index[k[j]])
        lower = float(lb.min())
        if best_upper - lower <= tol:
            break
        keep = lb <= best_upper
        if 2 * np.count_nonzero(keep) > MAX_INTERVALS:  # e.g. a curve deep in a wall: enough
            break
        piece, a, b, k = piece[keep], a[keep], b[keep], k[keep]
        m = 0.5 * (a + b)
        piece = np.concatenate([piece, piece])
        k = np.concatenate([k, k])
        a, b = np.concatenate([a, m]), np.concatenate([m, b])
    return Clearance(min(lower, best_upper), best_upper, best_t, best_k)
