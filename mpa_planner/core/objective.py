"""
The path cost of the paper (Eqs 7-13) and its certified variant, vectorised.

A population ``X`` has shape ``(n, 2N)``: row ``i`` holds the middle points
of agent ``i`` as ``[x1, y1, ..., xN, yN]``. Both objectives share the
paper's form ``cost = L (1 + rho V)``, ``L`` the length of the ``M``-point
polyline and ``cost = inf`` when a middle point lies inside an (inflated)
obstacle; they differ in the violation ``V``:

- ``"paper"``: ``V = sum_ij max(1 - d_ij / r_j, 0)``, ``d_ij`` the distance
  from interpolation point ``i`` to centre ``j`` (Eqs 9-11). Only the samples
  are checked.
- ``"certified"``: ``V = sum_ij max((r_j^2 + 2 r_j e' + l_i^2 - d_ij^2) / r_j^2, 0)``
  plus the excursion of the curve out of the bounds. ``e`` is the agent's
  proven deviation bound of the curve from its chords, ``h^2 / 8 * max|c''|``
  (``h = 1 / (M - 1)``, ``c''`` the second derivative in the spline
  parameter), ``e' = e + e^2 / (2 r_min)`` (so ``r^2 + 2 r e' >= (r + e)^2``
  for every radius) and ``l_i`` half the longer chord at sample ``i``. ``V == 0``
  proves that the whole continuous curve (and the ``M``-point polyline) keeps
  the margin from every obstacle: a chord whose two ends are at
  ``d^2 >= R^2 + (chord / 2)^2`` from a centre stays at ``>= R`` from it, and
  the curve is within ``e`` of the chord. The bound is exact for a chord whose
  closest point to the centre is its middle, which is how an optimal polyline
  wraps a circle, so it costs next to nothing in length. Near a miss a term
  grows like ``2 * depth / r`` (the paper's ``v`` like ``depth / r``); deep
  inside it tends to 1. The bounds term (the paper bounds only the middle
  points) adds, for the two inner Bezier control points of every cubic
  piece, their excursion beyond each box edge over ``0.01 * diagonal``: a
  piece lies in the convex hull of its control points, so 0 proves the curve
  inside the bounds.

Radii are inflated by ``margin`` in both (certified: also by ``1e-9`` m, so
rounding never breaks the proof). The whole population is evaluated with two
matrix products and a few array operations on persistent per-thread buffers:
one product maps the middle points to samples, half chords, knot curvatures
and control points; a second one gives every (obstacle, sample, agent) term
at once, and a third sums them. Above ``grid_threshold`` obstacles a
hierarchy of :class:`~mpa_planner.core.spatial.ObstacleGrid` supplies the
pairs near each sample instead, with the same values.

A scene on an occupancy map also has the map's occupied cells as exact squares
(certified objective; the paper's objective takes their circumscribed circles,
as the paper does). A sample's term there uses its distance to the squares'
union (see :meth:`PathCost._square_terms`): bounded from the map's exact
lattice clearance and computed exactly only where the bounds leave it open.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from .grid import lattice_node_bounds
from .scene import InvalidValueError, Scene
from .spatial import ObstacleGrid
from .spline import spline_basis

__all__ = ["PathCost", "CostTerms", "OBJECTIVES"]

OBJECTIVES = ("certified", "paper")
# finest grid cell = PAD_FACTOR x the straight chord length (span / (M - 1)), measured best
PAD_FACTOR = 1.0
LEVEL_RATIO = 2.0  # pad ratio of consecutive grids in the hierarchy, measured best
PAD_FLOOR = 0.005  # finest pad at least this fraction of the bounds diagonal
CELL_RATIO = 1.0  # grid cell edge / pad
_SLACK = 1e-9  # m added to the certified radii, so rounding never breaks "V == 0 => clear"
NEAREST_SQUARES = 8  # squares a point's exact distance looks at first (by their centres)
# reaches above the pad REACH_CAP_LEVELS below the top (scene-wide) one are charged, not paired
REACH_CAP_LEVELS = 2


@dataclass
class CostTerms:
    """Per-agent terms, each ``(n,)``: length L, violation V, middle point inside, cost."""

    length: np.ndarray
    violation: np.ndarray
    inside: np.ndarray
    cost: np.ndarray


@dataclass(frozen=True)
class BufferLayout:
    """
    Where each quantity lives in the buffer ``A`` ``(rows, n)`` of :meth:`PathCost.terms`.

    Slices of rows (see :meth:`PathCost._build_maps`): ``qq`` the squared norms of the
    ``num_queries`` query points (samples, then middle points), ``e`` the squared half
    chords, ``one`` ones, ``qx`` / ``qy`` the centred coordinates of the queries; certified
    only (else None): ``c2`` the scaled second derivatives at the knots, ``dev`` the
    curve-to-chord deviations, ``box`` the control points' excursions out of the bounds.
    ``block``: rows of a block, ``num_blocks`` of them; ``linear``: first row that
    ``W @ [X.T; 1]`` fills; ``rows``: rows of ``A``; ``summed``: first row the final product sums.
    """

    qq: slice
    e: slice
    one: slice
    qx: slice
    qy: slice
    block: int
    num_queries: int
    num_blocks: int
    linear: int
    rows: int
    summed: int
    c2: slice | None = None
    dev: slice | None = None
    box: slice | None = None


class PathCost:
    """
    Callable cost ``X (n, 2N) -> (n,)`` of a scene; see the module docstring.

    Attributes: ``lower``, ``upper`` ``(2N,)`` bounds of the decision vector,
    ``basis`` (:class:`~mpa_planner.core.spline.SplineBasis`), ``evaluations``
    (agents evaluated so far). Not safe to call from two threads at once
    (``evaluations``); make one per thread.
    """

    def __init__(
        self,
        scene: Scene,
        num_middle_points: int = 4,
        num_interpolation_points: int = 100,
        penalty: float = 100.0,
        margin: float = 0.0,
        objective: str = "certified",
        grid_threshold: int = 64,
        knots_t=None,
        end_tangents=None,
        costs=None,
        cost_weight: float = 0.0,
    ):
        if objective not in OBJECTIVES:
            raise InvalidValueError("objective", objective, f"must be one of {OBJECTIVES}")
        penalty = float(penalty)
        if not np.isfinite(penalty) or penalty < 0:
            raise InvalidValueError("penalty", penalty, "must be finite and >= 0")
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0:
            raise InvalidValueError("margin", margin, "must be finite and >= 0")
        cost_weight = float(cost_weight)
        if not np.isfinite(cost_weight) or cost_weight < 0:
            raise InvalidValueError("cost_weight", cost_weight, "must be finite and >= 0")
        if cost_weight > 0 and costs is None:
            raise InvalidValueError("costs", None, "a cost_weight > 0 needs a CostField")
        #: the traversal cost term ``cost_weight * integral of f ds`` (see costfield.py)
        self.costs = costs if cost_weight > 0 else None
        self.cost_weight = cost_weight if costs is not None else 0.0
        self.scene = scene
        self.objective = objective
        self.certified = objective == "certified"
        self.penalty = penalty
        self.margin = margin
        try:
            b = spline_basis(int(num_middle_points), int(num_interpolation_points), knots_t,
                             clamped=tuple(v is not None for v in end_tangents or (None, None)))
        except ValueError as e:
            field = (
                "knots_t"
                if "knots_t" in str(e)
                else "num_middle_points" if "middle" in str(e) else "num_interpolation_points"
            )
            value = {"knots_t": knots_t, "num_middle_points": num_middle_points}.get(
                field, num_interpolation_points
            )
            raise InvalidValueError(field, value, str(e).split(": ", 1)[-1]) from None
        self.basis = b
        # a window of a longer spline (see windows.py): dc/dt at its clamped ends, (x, y) rows
        self._tangents = np.array(
            [[complex(v).real, complex(v).imag] for v in end_tangents or () if v is not None]
        ).reshape(-1, 2)
        self._end_tangents = tuple(end_tangents or (None, None))
        n, m = b.num_middle_points, b.num_interpolation_points
        self.num_middle_points, self.num_interpolation_points = n, m
        self.dim = 2 * n
        self.lower = np.tile(scene.lower, n)
        self.upper = np.tile(scene.upper, n)
        # Work in coordinates centred on the bounds, so squared distances keep their digits.
        self._centre = 0.5 * (scene.lower + scene.upper)
        self._build_maps(scene, b)
        obs = scene.obstacle_array
        sq = scene.square_array
        if not self.certified and len(sq):  # the paper: circumscribed circles
            obs = np.vstack([obs, np.column_stack([sq[:, :2], np.sqrt(2.0) * sq[:, 2]])])
            sq = sq[:0]
        self.num_obstacles = len(obs)
        self.num_squares = len(sq)
        self._ox = obs[:, 0] - self._centre[0]
        self._oy = obs[:, 1] - self._centre[1]
        # radii the terms use: inflated by the margin (certified: and the slack)
        self._r = obs[:, 2] + margin
        if self.certified:
            self._r += _SLACK
        self._r_min = float(self._r.min()) if len(obs) else 0.0
        self._half_inv_r_min = 0.5 / self._r_min if len(obs) else 0.0
        self._oz = self._ox + 1j * self._oy
        # circle pairs from grid indexes, and the squares' own terms, instead of the dense product
        self.use_pairs = len(obs) > grid_threshold or len(sq) > 0
        self._build_pair_rows(dense=not self.use_pairs)
        self.grid: _PairIndex | None = None
        if self.use_pairs:
            span = abs(complex(*scene.goal) - complex(*scene.start))
            diag = float(np.hypot(*(scene.upper - scene.lower)))
            pad = max(PAD_FACTOR * span / (m - 1), PAD_FLOOR * diag, 1e-6)
            if len(obs):
                self.grid = _PairIndex(self._oz, self._r, pad, diag)
            if len(sq):
                self._sq_h = sq[:, 2].copy()
                self._sq_m = margin + _SLACK
                # the map's exact clearance on its half-cell lattice (centred coordinates)
                grid = scene.grid
                self._lat = grid.clearance_lattice()
                self._lat_step = 0.5 * grid.resolution
                self._lat_cap = grid.lattice_cap
                self._lat_x0 = grid.origin[0] - self._centre[0]
                self._lat_y0 = grid.origin[1] - self._centre[1]
                self._sq_inv_s2 = 1.0 / (0.5 * grid.resolution + self._sq_m) ** 2
                self._sq_tree = grid.square_tree()
        self.evaluations = 0
        self.best_feasible: np.ndarray | None = None
        self.best_feasible_length = np.inf
        self._local = threading.local()

    def _build_maps(self, scene: Scene, b) -> None:
        """
        Row layout of the buffer ``A`` ``(R, n)`` (rows: quantities, columns: agents).

        Five blocks of ``B = Q + (M + 1) [+ (N + 2)]`` rows each: ``QQ`` (filled:
        ``|q|^2`` of the ``Q = M + N`` query points — samples, then middle points —,
        certified minus ``l^2``; then the squared half chords; then (certified)
        ``|c''|^2 (h^2/8)^2`` at the knots), ``ONE`` (1 for the queries), (certified)
        ``DEV`` (``e'`` for the samples, 0 for the middle points), ``X`` and ``Y``
        (centred x and y of the queries, the half chords with a zero row at both
        ends, c'' times ``h^2/8``). The first ``Q`` rows of the blocks, one block
        apart, are the second product's inputs; squaring ``X`` and ``Y`` and adding
        them fills ``QQ`` in one operation. Then (certified) the scaled excursions
        of the pieces' inner Bezier control points out of the four box edges
        ``(4 * 2 (N + 1))``. ``X``, ``Y`` and the box rows are ``W @ [X.T; 1]``; the
        last column of ``W`` holds the start, goal and constant terms.
        """
        n, m = b.num_middle_points, b.num_interpolation_points
        s, g = np.array(scene.start), np.array(scene.goal)
        vals = b.values  # (M, N+2)
        half = np.zeros((m + 1, vals.shape[1]))
        half[1:-1] = 0.5 * np.diff(vals, axis=0)
        qmap = np.vstack([vals, np.eye(n + 2, vals.shape[1])[1:-1]])  # (Q, C)
        nq = qmap.shape[0]
        hh = (1.0 / (m - 1)) ** 2 / 8.0 * (1.0 + 1e-9)
        x0, x1, y0, y1 = (v - self._centre[i // 2] for i, v in enumerate(np.ravel(scene.bounds)))
        inv_bscale = 1.0 / (
            0.01 * float(np.hypot(x1 - x0, y1 - y0))
        )  # excursions per 1 % of the diagonal
        ctrl = self._inner_control_points(b)  # (2 (N+1), N+2)
        parts = [(qmap, 1.0, True), (half, 1.0, False)]  # (map, scale, a point map)
        if self.certified:
            parts.append((b.second_at_knots, hh, False))
        B = sum(p[0].shape[0] for p in parts)  # rows of a block
        nb = 5 if self.certified else 4
        x_block = (nb - 2) * B
        r = {"qq": slice(0, nq), "e": slice(nq, nq + m + 1), "one": slice(B, B + nq)}
        if self.certified:
            r["c2"] = slice(nq + m + 1, B)
            r["dev"] = slice(2 * B, 2 * B + nq)

        def rows_of(blk, comp, scale, point):
            w = np.zeros((blk.shape[0], 2 * n + 1))
            w[:, comp:2 * n:2] = blk[:, 1:n + 1]
            w[:, -1] = blk[:, 0] * s[comp] + blk[:, n + 1] * g[comp]
            w[:, -1] += blk[:, n + 2:] @ self._tangents[:, comp]  # clamped ends: constants
            if point:  # rows sum to 1: centre them
                w[:, -1] -= self._centre[comp]
            return w * scale

        W = [rows_of(blk, comp, scale, point) for comp in (0, 1) for blk, scale, point in parts]
        for comp, name in ((0, "x"), (1, "y")):
            base = x_block + comp * B
            r["q" + name] = slice(base, base + nq)
        pos = x_block + 2 * B
        if self.certified:
            sc = inv_bscale
            for name, comp, sign, edge in (
                ("bx0", 0, -1, x0),
                ("bx1", 0, 1, x1),
                ("by0", 1, -1, y0),
                ("by1", 1, 1, y1),
            ):
                w = rows_of(ctrl, comp, sign * sc, True)
                w[:, -1] -= sign * sc * edge  # sc * (edge - c) or sc * (c - edge)
                W.append(w)
                pos += len(ctrl)
        boxes = slice(x_block + 2 * B, pos) if self.certified else None
        self.layout = BufferLayout(
            block=B, num_queries=nq, num_blocks=nb, linear=x_block, rows=pos,
            summed=boxes.start if self.certified else pos, box=boxes, **r)
        W = np.vstack(W)  # (rows - linear, 2N+1)
        # a row of W sees only the x (or only the y) coordinates and the constant: four products
        # of half the width, (rows of the buffer from ``linear`` on, coordinate, matrix)
        cols = [np.r_[np.arange(comp, 2 * n, 2), 2 * n] for comp in (0, 1)]
        runs = [(slice(0, B), 0), (slice(B, 2 * B), 1)]
        if self.certified:
            c = len(ctrl)
            runs += [(slice(2 * B, 2 * B + 2 * c), 0), (slice(2 * B + 2 * c, 2 * B + 4 * c), 1)]
        self._W_runs = [
            (sl, comp, np.ascontiguousarray(W[sl][:, cols[comp]])) for sl, comp in runs
        ]

    @staticmethod
    def _inner_control_points(b) -> np.ndarray:
        """
        Map ``(2 P, N+2)`` from the knots to the inner Bezier control points of the ``P`` pieces.

        A piece ``a0 + a1 s + a2 s^2 + a3 s^3`` (``s`` in [0, 1]) has control points
        ``a0``, ``a0 + a1/3``, ``a0 + 2 a1/3 + a2/3``, ``a0 + a1 + a2 + a3`` and lies in
        their convex hull; the outer two are knots, inside the bounds already.
        """
        c = b.coefficients  # (4, P, K), highest power first
        w = np.diff(b.knots_t)[:, None]
        a2, a1, a0 = c[1] * w**2, c[2] * w, c[3]  # (a3 is not needed)
        return np.vstack([a0 + a1 / 3.0, a0 + 2.0 * a1 / 3.0 + a2 / 3.0])

    def _build_pair_rows(self, dense: bool) -> None:
        """
        Rows of the second product, one per obstacle, and the weights that sum its terms.

        Certified: ``[-1, (r^2 - |o|^2), 2r, 2ox, 2oy] / r^2`` applied to
        ``[|q|^2 - l^2, 1, e', qx, qy]`` gives ``(r^2 + 2 r e' + l^2 - |q - o|^2) / r^2``,
        positive where the term violates; at a middle point (``e' = l = 0``)
        positive where it lies inside. Paper: ``[1, |o|^2, -2ox, -2oy] / r^2``
        applied to ``[|q|^2, 1, qx, qy]`` gives ``|q - o|^2 / r^2``.
        ``_sum`` ``(2, rows)`` sums the tail ``[box excursions | terms | 1]`` of the
        buffer (see :class:`_Workspace`): row 0 gives V, row 1 the middle points'
        terms (> 0 where one is inside). Certified terms are
        ``max(value, 0)``; paper terms ``min(d / r, 1)``, whose ``1 - term`` is
        summed as ``count - sum`` (exact 0 when every term is 1, else within
        ``count * eps``). ``dense=False`` (the grid path): no dense terms.
        """
        ox, oy, r = self._ox, self._oy, self._r
        r2 = r * r
        oo = ox * ox + oy * oy
        if self.certified:
            rows = np.column_stack([-np.ones_like(r), r2 - oo, 2 * r, 2 * ox, 2 * oy])
        else:
            rows = np.column_stack([np.ones_like(r), oo, -2 * ox, -2 * oy])
        self._O = np.ascontiguousarray(rows / r2[:, None])
        lay = self.layout
        m, nq = self.num_interpolation_points, lay.num_queries
        k = self.num_obstacles if dense else 0
        nb = lay.rows - lay.summed  # box rows ahead of P
        terms = np.zeros((k, nq))
        terms[:, :m] = 1.0
        knots = np.zeros((k, nq))
        knots[:, m:] = 1.0
        self._sum = np.zeros((2, nb + k * nq + 1))
        if self.certified:  # terms max(value, 0)
            self._sum[0, :nb] = 1.0
            self._sum[0, nb:-1] = terms.ravel()
            self._sum[1, nb:-1] = knots.ravel()
        else:  # terms min(d / r, 1): sum 1 - term
            self._sum[0, nb:-1] = -terms.ravel()
            self._sum[0, -1] = k * m
            self._sum[1, nb:-1] = -knots.ravel()
            self._sum[1, -1] = k * (nq - m)
        self._twos = np.full(m + 1, 2.0)

    # ------------------------------------------------------------------ public
    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.terms(X).cost

    def samples(self, X: np.ndarray) -> np.ndarray:
        """Interpolation points ``(n, M)`` complex of a population ``(n, 2N)``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        vals, n = self.basis.values, self.num_middle_points
        s, g = complex(*self.scene.start), complex(*self.scene.goal)
        z = X[:, 0::2] + 1j * X[:, 1::2]
        out = z @ vals[:, 1:n + 1].T + vals[:, 0] * s + vals[:, n + 1] * g
        return out + vals[:, n + 2:] @ (self._tangents[:, 0] + 1j * self._tangents[:, 1])

    def length_of(self, x) -> float:
        """Length L (m) of middle points ``x`` ``(2N,)`` (thread-safe: no shared buffers)."""
        return float(np.abs(np.diff(self.samples(np.asarray(x, float)[None, :])[0])).sum())

    def knot_vector(self, x) -> np.ndarray:
        """Return what the basis maps apply to ``(C,)`` complex for middle points ``x (2N,)``."""
        x = np.asarray(x, float)
        return self.basis.columns(complex(*self.scene.start), x[0::2] + 1j * x[1::2],
                                  complex(*self.scene.goal), self._end_tangents)

    def terms(self, X: np.ndarray) -> CostTerms:
        """
        Length, violation, middle-point-inside flag and cost of each agent of ``X`` ``(n, 2N)``.

        Also keeps the cheapest agent seen with ``V == 0`` (certified objective; without a cost
        term the shortest): :attr:`best_feasible` ``(2N,)`` or None, and its cost
        :attr:`best_feasible_length` (its length when there is no cost term).
        """
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        t = self._terms(X)
        if self.certified:
            ok = (t.violation == 0.0) & np.isfinite(t.cost)
            if ok.any():
                j = int(np.argmin(np.where(ok, t.cost, np.inf)))
                if t.cost[j] < self.best_feasible_length:
                    self.best_feasible_length = float(t.cost[j])
                    self.best_feasible = X[j].copy()
        return t

    def traversal_of(self, x) -> float:
        """``integral of f ds`` (m) along the M-point polyline of ``x`` ``(2N,)``; 0 without."""
        if self.costs is None:
            return 0.0
        z = self.samples(np.asarray(x, float)[None, :])[0]
        return self.costs.integral(np.column_stack([z.real, z.imag]))

    def _terms(self, X: np.ndarray) -> CostTerms:
        n = X.shape[0]
        self.evaluations += n
        w = self._workspace(n)
        nm = self.num_middle_points
        w.xa[0, :nm] = X[:, 0::2].T
        w.xa[1, :nm] = X[:, 1::2].T
        for rows, comp, Wc in self._W_runs:  # X, Y (and box) blocks
            np.matmul(Wc, w.xa[comp], out=w.lin[rows])
        np.square(w.xy, out=w.sq)
        np.add(w.sq_x, w.sq_y, out=w.QQ)  # |q|^2, (half chord)^2 (, |c''|^2)
        np.sqrt(w.e, out=w.es)
        length = self._twos @ w.es
        if self.costs is not None:
            self._traversal = self._traversal_terms(w, n)
        if self.num_obstacles == 0 and not self.certified:
            zero = np.zeros(n)
            return self._finish(length, zero, zero.astype(bool))
        if self.certified:
            # deviation bound of the curve from its chords: h^2/8 max|c''|; c'' is
            # piecewise linear in t, so its norm peaks at a knot
            e2 = np.maximum.reduce(w.c2, axis=0)  # (n,) e^2
            dev = np.sqrt(e2)
            e = dev.copy() if self.num_squares else None
            # (r + e)^2 <= r^2 + 2 r e' for every r >= r_min, with e' = e + e^2 / (2 r_min)
            e2 *= self._half_inv_r_min
            dev += e2
            np.maximum(w.e_lo, w.e_hi, out=w.ll)  # (M, n) (longer half chord)^2
            if self.use_pairs:
                return self._grid_terms(
                    w.A, w.ll, dev, e, length, np.maximum(w.box, 0.0).sum(axis=0)
                )
            np.subtract(w.qq_m, w.ll, out=w.qq_m)
            w.dev_m[...] = dev
        elif self.use_pairs:
            return self._grid_terms(w.A, None, None, None, length, None)
        np.matmul(self._O, w.aq, out=w.P)  # (K, Q n)
        if self.certified:
            np.maximum(w.Z, 0.0, out=w.Z)  # box excursions and terms
        else:
            np.clip(w.P, 0.0, 1.0, out=w.P)  # (d / r)^2, rounding kept >= 0
            np.sqrt(w.P, out=w.P)  # min(d / r, 1)
        s = self._sum @ w.Z  # (2, n): V, inside
        return self._finish(length, s[0], s[1] > 0.0)

    def _workspace(self, n: int) -> "_Workspace":
        """Return this thread's buffers for ``n`` agents (a few sizes kept)."""
        spaces = getattr(self._local, "spaces", None)
        if spaces is None:
            spaces = self._local.spaces = {}
        w = spaces.get(n)
        if w is None:
            if len(spaces) >= 4:
                spaces.pop(next(iter(spaces)))
            w = spaces[n] = _Workspace(self, n)
        return w

    # ----------------------------------------------------------------- private
    def _traversal_terms(self, w, n: int) -> np.ndarray:
        """
        ``(n,)`` ``integral of f ds`` along each agent's polyline (trapezoids).

        ``sum_i f_i (h_i + h_{i+1})``, ``h`` the half chords (zero before the first sample and
        after the last): the M samples' costs weighted by the half chords on their sides.
        """
        m, lay = self.num_interpolation_points, self.layout
        x = w.A[lay.qx.start:lay.qx.start + m] + self._centre[0]
        y = w.A[lay.qy.start:lay.qy.start + m] + self._centre[1]
        g = self.costs.at(x, y)  # (M, n)
        return np.einsum("mn,mn->n", g, w.es[:-1] + w.es[1:])

    def _finish(self, length, violation, inside) -> CostTerms:
        """``L (1 + rho V)`` + the cost term; infinite where a middle point is inside (Eq. 13)."""
        cost = violation * self.penalty
        cost += 1.0
        cost *= length
        if self.costs is not None:
            cost += self.cost_weight * self._traversal
        cost[inside] = np.inf
        return CostTerms(length, violation, inside, cost)

    def _grid_terms(self, A, ll, dev, e, length, bounds_v) -> CostTerms:
        """
        Return the same terms from the grid indexes.

        ``A`` as in :meth:`terms`; certified: ``ll`` ``(M, n)`` squared longer half chord, ``dev``
        ``(n,)`` e', ``e`` ``(n,)`` the deviation bound (with squares), ``bounds_v`` ``(n,)``.
        """
        m, n = self.num_interpolation_points, A.shape[1]
        x, y = (
            A[self.layout.qx].ravel(),
            A[self.layout.qy].ravel(),
        )  # centred; index = point * n + agent
        ms = m * n  # samples first, then middle points
        z = np.empty(len(x), dtype=complex)
        z.real, z.imag = x, y
        violation = np.zeros(n) if bounds_v is None else bounds_v
        inside = np.zeros(n, dtype=bool)
        if self.grid is not None:
            v, knot_in = self._circle_terms(z, ll, dev, ms, n)
            violation += v
            inside |= knot_in
        if self.num_squares:
            v, knot_in = self._square_terms(z, ll, e, ms, n)
            violation += v
            inside |= knot_in
        return self._finish(length, violation, inside)

    def _circle_terms(self, z, ll, dev, ms, n):
        """Per-agent V ``(n,)`` and middle point inside ``(n,)`` of the circles, by pairs."""
        m = self.num_interpolation_points
        reach = np.zeros(len(z))
        if self.certified:
            # a sample's term can be > 0 only within r + reach of a centre:
            # sqrt(r^2 + 2 r e' + l^2) - r, largest for the smallest radius
            rm = self._r_min
            t = reach[:ms].reshape(m, n)
            np.add(ll, rm * rm + 2.0 * rm * dev, out=t)
            np.sqrt(t, out=t)
            t -= rm
        pid, k, d2, over = self.grid.near(z, reach)
        r = self._r[k]
        r2 = r * r
        knot = pid >= ms
        inside = np.zeros(n, dtype=bool)
        inside[pid[knot & (d2 < r2)] % n] = True  # middle point strictly within r
        s = np.flatnonzero(~knot)
        pid, k, d2, r, r2 = pid.take(s), k.take(s), d2.take(s), r.take(s), r2.take(s)
        a = pid % n
        if self.certified:
            v = r * dev.take(a)
            v *= 2.0
            v += r2
            v += ll.ravel().take(pid)
            v -= d2
            v /= r2
        else:
            v = 1.0 - np.sqrt(d2) / r
        np.maximum(v, 0.0, out=v)
        return (
            np.bincount(a, weights=v, minlength=n) + self.grid.over_terms(over, reach, n),
            inside,
        )

    def _square_terms(self, z, ll, e, ms, n):
        """
        Per-agent V ``(n,)`` and middle point inside ``(n,)`` of the map's squares (certified).

        A sample keeps the margin ``mm`` along its chords, and the curve within ``e`` of
        them, when its distance to the squares' union is at least
        ``T = sqrt((mm + e)^2 + l^2)``: along a chord the squared distance to a union of
        convex sets drops at most by ``l^2`` below its smaller end value, as it does to a
        point. Its term is ``max(T^2 - d^2, 0) / (h + mm)^2``, ``d`` that distance: bounded
        from the map's exact clearance at the nearest lattice point (or, where that
        leaves it open, the four around the sample; 1-Lipschitz); a sample whose lower bound
        reaches ``T`` keeps it, one whose upper
        bound ``d`` stays below ``T`` does not (``d`` is used), and for the others ``d`` is
        computed exactly (the nearest square, by pairs). Middle points within ``mm`` are inside.
        """
        m, mm = self.num_interpolation_points, self._sq_m
        need = np.empty(len(z))  # T for samples, mm for knots
        t = need[:ms].reshape(m, n)
        np.add(ll, ((mm + e) ** 2)[None, :], out=t)
        np.sqrt(t, out=t)
        need[ms:] = mm
        lo, d = self._lattice_bounds(z, need)
        amb = np.flatnonzero((lo < need) & (d >= need))  # only these need the squares
        if len(amb):
            d[amb] = self._square_distance(z.take(amb), need.take(amb))
        inside = np.zeros(n, dtype=bool)
        inside[np.flatnonzero(d[ms:] < mm) % n] = True
        ds, ts = d[:ms], need[:ms]
        bad = np.flatnonzero(ds < ts)
        v = (np.square(ts.take(bad)) - np.square(np.maximum(ds.take(bad), 0.0))) * self._sq_inv_s2
        return np.bincount(bad % n, weights=v, minlength=n), inside

    def _square_distance(self, z, need):
        """
        Return the exact distance ``(P,)`` from points ``z`` (centred) to the exposed squares.

        Exact where it is below ``need`` (else some value >= ``need``): the :data:`NEAREST_SQUARES`
        squares with the nearest centres (k-d tree of the map), and all squares near the few points
        whose list is full.
        """
        tree, sq = self._sq_tree, self.scene.square_array
        h = self._sq_h
        hmax = float(h.max())
        xy = np.column_stack([z.real + self._centre[0], z.imag + self._centre[1]])
        dist, idx = tree.query(
            xy, k=NEAREST_SQUARES, distance_upper_bound=float(need.max()) + np.sqrt(2.0) * hmax
        )
        valid = idx < len(sq)
        j = np.where(valid, idx, 0)
        dx = np.maximum(np.abs(xy[:, :1] - sq[j, 0]) - h[j], 0.0)
        dy = np.maximum(np.abs(xy[:, 1:] - sq[j, 1]) - h[j], 0.0)
        box = np.where(valid, np.hypot(dx, dy), np.inf)
        out = box.min(axis=1)
        # a full list may have left out the nearest square: within the bound, every centre counts
        full = np.flatnonzero(valid[:, -1] & (dist[:, -1] <= out + np.sqrt(2.0) * hmax))
        if len(full):
            lists = tree.query_ball_point(xy[full], need.take(full) + np.sqrt(2.0) * hmax)
            for row, members in zip(full, lists):
                if members:
                    m = np.asarray(members)
                    ddx = np.maximum(np.abs(xy[row, 0] - sq[m, 0]) - h[m], 0.0)
                    ddy = np.maximum(np.abs(xy[row, 1] - sq[m, 1]) - h[m], 0.0)
                    out[row] = min(out[row], float(np.hypot(ddx, ddy).min()))
        return out

    def _lattice_bounds(self, z, need):
        """
        Return lower and upper bounds ``(P,)`` of the distance from points ``z`` to the squares.

        ``z`` centred, complex; :func:`~mpa_planner.core.grid.lattice_node_bounds` of the
        nearest lattice point, and for the points whose bounds straddle ``need`` of the 4
        around them.
        """
        lat, step = self._lat, self._lat_step
        u = z.real - self._lat_x0
        u /= step
        v = z.imag - self._lat_y0
        v /= step
        w = lat.shape[1]
        j = np.clip(np.rint(u), 0, w - 1).astype(np.intp)
        i = np.clip(np.rint(v), 0, lat.shape[0] - 1).astype(np.intp)
        flat = lat.ravel()
        r = np.hypot(u - j, v - i)
        r *= step
        lo, hi = lattice_node_bounds(flat.take(i * w + j), r, self._lat_cap)
        # a point off the map: the curve leaves the bounds, which the bounds term charges already;
        # counted as a violation here too rather than looked up
        off = r > step
        hi[off] = 0.0
        amb = np.flatnonzero((lo < need) & (hi >= need))
        if len(amb):
            ua, va = u.take(amb), v.take(amb)
            ja = np.clip(np.floor(ua), 0, w - 2).astype(np.intp)
            ia = np.clip(np.floor(va), 0, lat.shape[0] - 2).astype(np.intp)
            fu, fv = ua - ja, va - ia
            base = ia * w + ja
            la, ha = lo.take(amb), hi.take(amb)
            for di, dj in ((0, 0), (0, 1), (1, 0), (1, 1)):
                lk, hk = lattice_node_bounds(flat.take(base + (di * w + dj)),
                                             step * np.hypot(fu - dj, fv - di), self._lat_cap)
                np.maximum(la, lk, out=la)
                np.minimum(ha, hk, out=ha)
            lo[amb], hi[amb] = la, ha
        return lo, hi


class _PairIndex:
    """
    A hierarchy of :class:`~mpa_planner.core.spatial.ObstacleGrid` over discs.

    Discs ``(centres, radii)`` in centred coordinates; it gives the (point, disc) pairs near a set
    of points, each once.
    """

    def __init__(self, centres: np.ndarray, radii: np.ndarray, pad: float, diag: float):
        self.centres, self.radii = centres, radii
        self.r_max = float(radii.max())
        self.pad = pad
        self._grids = [ObstacleGrid(centres, radii, pad=pad, cell=CELL_RATIO * pad)]
        # pads of the grid hierarchy, up to one that spans the whole scene and its obstacles
        extent = diag + 2.0 * self.r_max + float(np.max(np.abs(np.r_[centres.real, centres.imag])))
        levels = 1 + max(0, int(np.ceil(np.log(extent / pad) / np.log(LEVEL_RATIO))))
        self._pads = pad * LEVEL_RATIO ** np.arange(levels)
        # reaches beyond a quarter of the whole extent are not paired but charged (over_terms)
        self._top = max(0, levels - 1 - REACH_CAP_LEVELS)
        self.reach_cap = float(self._pads[self._top])

    def _level(self, k: int) -> ObstacleGrid:
        """
        Grid ``k`` of the hierarchy.

        Pad and cell ``LEVEL_RATIO^k`` times level 0's, built on first use.
        """
        while len(self._grids) <= k:
            pad = self.pad * LEVEL_RATIO ** len(self._grids)
            self._grids.append(
                ObstacleGrid(self.centres, self.radii, pad=pad, cell=CELL_RATIO * pad)
            )
        return self._grids[k]

    def near(self, z, reach):
        """
        Pairs ``(point, disc, |p - o|^2)`` for flat points ``z`` ``(P,)`` complex, each pair once.

        All with ``|p - o| < r + reach``, and some more (the filter uses the largest ``r``); and
        the points whose reach is beyond :attr:`reach_cap` (not paired: the caller charges them).

        A point looks in its own cell of the finest grid whose pad covers its
        reach (grids of growing pads, :data:`LEVEL_RATIO` apart).
        """
        over = np.zeros(0, dtype=np.intp)
        if not len(reach) or reach.max() <= self.pad:
            found = [self._grids[0].pairs(z.real, z.imag)]
        else:
            level = np.searchsorted(self._pads, reach)  # first pad >= reach
            top = int(level.max())
            found = []
            order = np.argsort(level, kind="stable")
            bounds = np.searchsorted(level[order], np.arange(top + 2))
            for k in range(top + 1):
                sel = order[bounds[k]:bounds[k + 1]]
                if not len(sel):
                    continue
                if k <= self._top:
                    zs = z.take(sel)
                    pid, kk = self._level(k).pairs(zs.real, zs.imag)
                    found.append((sel[pid], kk))
                else:
                    over = np.concatenate([over, sel])
            if not found:
                found = [(np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp))]
        pid, k = found[0] if len(found) == 1 else (np.concatenate(f) for f in zip(*found))
        w = z.take(pid)
        w -= self.centres.take(k)
        d2 = w.real * w.real
        d2 += w.imag * w.imag
        lim = self.r_max + reach  # one bound a point, for every radius
        lim *= lim
        hit = np.flatnonzero(d2 < lim.take(pid))
        return pid.take(hit), k.take(hit), d2.take(hit), over

    def over_terms(self, over, reach, n):
        """
        Per-agent charge ``(n,)`` of the points beyond the cap.

        ``1 + reach / cap`` each (> 0, so ``V = 0`` still proves clearance; such a curve swings
        wider than a quarter of the scene between two samples).
        """
        if not len(over):
            return 0.0
        return np.bincount(over % n, weights=1.0 + reach.take(over) / self.reach_cap, minlength=n)


class _Workspace:
    """
    Buffers of :meth:`PathCost.terms` for ``n`` agents, with their fixed views.

    One buffer holds ``A`` ``(rows, n)`` (layout: :class:`BufferLayout`)
    followed by the second product's terms ``(K Q, n)`` and a row of ones; its
    tail from the box rows on, ``Z``, is summed by one product at the end. The
    constant rows (the ones, and ``e`` = 0 at the middle points) persist between
    calls; the rest is overwritten by each call.
    """

    def __init__(self, cost: PathCost, n: int):
        lay, m = cost.layout, cost.num_interpolation_points
        nq, B, R = lay.num_queries, lay.block, lay.rows
        k = 0 if cost.use_pairs else cost.num_obstacles  # the pair path has no dense terms
        self.xa = np.empty((2, cost.num_middle_points + 1, n))  # x and y of the middle points, 1
        self.xa[:, -1] = 1.0
        self.buf = np.zeros((R + k * nq + 1, n))
        self.A = A = self.buf[:R]
        A[lay.one] = 1.0
        self.buf[-1] = 1.0
        x0 = lay.linear
        self.lin = A[x0:]
        self.xy = A[x0:x0 + 2 * B]  # the X and Y blocks
        self.sq = np.empty(self.xy.shape)
        self.sq_x, self.sq_y = self.sq[:B], self.sq[B:]
        self.QQ = A[:B]
        self.e = A[lay.e]
        self.es = np.empty(self.e.shape)
        self.e_lo, self.e_hi = self.e[:-1], self.e[1:]
        self.qq_m = A[:m]
        if cost.certified:
            self.c2 = A[lay.c2]
            self.ll = np.empty((m, n))
            self.dev_m = A[lay.dev.start:lay.dev.start + m]
            self.box = A[lay.box]
        # the second product's inputs: the first Q rows of the first n_in blocks, B rows apart
        nb = lay.num_blocks
        self.aq = A[:nb * B].reshape(nb, B, n)[:, :nq].reshape(nb, nq * n)
        assert np.shares_memory(self.aq, A)
        self.P = self.buf[R:R + k * nq].reshape(k, nq * n)
        self.Z = self.buf[lay.summed:]
