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
at once, and a third sums them (the buffer: :mod:`~mpa_planner.core.cost_layout`). Above
``grid_threshold`` obstacles a hierarchy of :class:`~mpa_planner.core.spatial.ObstacleGrid`
supplies the pairs near each sample instead, with the same values (both back-ends:
:mod:`~mpa_planner.core.circle_terms`).

A scene on an occupancy map also has the map's occupied cells as exact squares
(certified objective; the paper's objective takes their circumscribed circles,
as the paper does). A sample's term there uses its distance to the squares'
union (:mod:`~mpa_planner.core.square_terms`): bounded from the map's exact
lattice clearance and computed exactly only where the bounds leave it open.
The cheapest agent certified clear so far is kept by :class:`BestCertified`.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from .circle_terms import Circles, DenseCircles, PairedCircles
from .cost_layout import Workspace, linear_maps
from .scene import InvalidValueError, Scene
from .spline import spline_basis
from .square_terms import SquareTerms

__all__ = ["PathCost", "CostTerms", "BestCertified", "OBJECTIVES"]

OBJECTIVES = ("certified", "paper")
_SLACK = 1e-9  # m added to the certified radii, so rounding never breaks "V == 0 => clear"


@dataclass
class CostTerms:
    """Per-agent terms, each ``(n,)``: length L, violation V, middle point inside, cost."""

    length: np.ndarray
    violation: np.ndarray
    inside: np.ndarray
    cost: np.ndarray


class BestCertified:
    """
    The cheapest agent seen with ``V == 0`` and a finite cost (the certified objective).

    :attr:`x` ``(2N,)`` or None, and its cost :attr:`cost` (its length when there is no cost
    term). A penalty method ends on the boundary, often a hair inside it: this agent answers then.
    """

    def __init__(self):
        self.x: np.ndarray | None = None
        self.cost = np.inf

    def offer(self, X: np.ndarray, t: CostTerms) -> None:
        """Keep the cheapest certified agent of ``X`` ``(n, 2N)`` with terms ``t``, if cheaper."""
        ok = (t.violation == 0.0) & np.isfinite(t.cost)
        if ok.any():
            j = int(np.argmin(np.where(ok, t.cost, np.inf)))
            if t.cost[j] < self.cost:
                self.cost = float(t.cost[j])
                self.x = X[j].copy()


class PathCost:
    """
    Callable cost ``X (n, 2N) -> (n,)`` of a scene; see the module docstring.

    Attributes: ``lower``, ``upper`` ``(2N,)`` bounds of the decision vector,
    ``basis`` (:class:`~mpa_planner.core.spline.SplineBasis`), ``evaluations``
    (agents evaluated so far), ``best`` (:class:`BestCertified`, certified objective).
    Not safe to call from two threads at once (``evaluations``); make one per thread.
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
        penalty, margin, cost_weight = _checked(objective, penalty, margin, cost_weight, costs)
        #: the traversal cost term ``cost_weight * integral of f ds`` (see costfield.py)
        self.costs = costs if cost_weight > 0 else None
        self.cost_weight = cost_weight if costs is not None else 0.0
        self.scene = scene
        self.objective = objective
        self.certified = objective == "certified"
        self.penalty = penalty
        self.margin = margin
        self.basis = b = _basis(num_middle_points, num_interpolation_points, knots_t,
                                end_tangents)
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
        self.layout, self._W_runs = linear_maps(scene, b, self._centre, self._tangents,
                                                self.certified)
        self._twos = np.full(m + 1, 2.0)
        self._build_obstacles(scene, margin, grid_threshold)
        self.evaluations = 0
        self.best = BestCertified()
        self._local = threading.local()

    def _build_obstacles(self, scene, margin, grid_threshold) -> None:
        """Build the circles' back-end (dense or by pairs) and the map's squares (certified)."""
        obs = scene.obstacle_array
        sq = scene.square_array
        if not self.certified and len(sq):  # the paper: circumscribed circles
            obs = np.vstack([obs, np.column_stack([sq[:, :2], np.sqrt(2.0) * sq[:, 2]])])
            sq = sq[:0]
        self.num_obstacles = len(obs)
        self.num_squares = len(sq)
        circles = self._circles = Circles(obs, self._centre, margin, self.certified, _SLACK)
        # circle pairs from grid indexes, and the squares' own terms, instead of the dense product
        self.use_pairs = len(obs) > grid_threshold or len(sq) > 0
        m = self.num_interpolation_points
        self._dense = DenseCircles(circles, self.layout, m, self.certified,
                                   0 if self.use_pairs else len(obs))
        self._paired = self._squares = None
        if self.use_pairs and len(obs):
            span = abs(complex(*scene.goal) - complex(*scene.start))
            diag = float(np.hypot(*(scene.upper - scene.lower)))
            self._paired = PairedCircles(circles, m, self.certified, span, diag)
        if self.use_pairs and len(sq):
            self._squares = SquareTerms(scene, sq, margin + _SLACK, self._centre)

    @property
    def circle_backend(self) -> str:
        """Which back-end gives the circles' terms: ``"dense"`` or ``"pairs"`` (by index)."""
        return "pairs" if self._paired is not None else "dense"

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

        Certified: the cheapest agent with ``V == 0`` is offered to :attr:`best`.
        """
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        t = self._terms(X)
        if self.certified:
            self.best.offer(X, t)
        return t

    def traversal_of(self, x) -> float:
        """``integral of f^power ds`` (m) along the M-point polyline of ``x`` ``(2N,)``, else 0."""
        if self.costs is None:
            return 0.0
        z = self.samples(np.asarray(x, float)[None, :])[0]
        return self.costs.integral(np.column_stack([z.real, z.imag]))

    def _terms(self, X: np.ndarray) -> CostTerms:
        n = X.shape[0]
        w, length = self._linear(X)
        if self.num_obstacles == 0 and not self.certified:
            zero = np.zeros(n)
            return self._finish(length, zero, zero.astype(bool))
        if self.certified:
            dev, e = self._deviation(w)
            if self.use_pairs:
                return self._grid_terms(
                    w.A, w.ll, dev, e, length, np.maximum(w.box, 0.0).sum(axis=0)
                )
            np.subtract(w.qq_m, w.ll, out=w.qq_m)
            w.dev_m[...] = dev
        elif self.use_pairs:
            return self._grid_terms(w.A, None, None, None, length, None)
        violation, inside = self._dense.terms(w)
        return self._finish(length, violation, inside)

    def _linear(self, X: np.ndarray):
        """Return ``(workspace, length (n,))`` after the linear maps of ``X`` ``(n, 2N)``."""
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
        return w, length

    def _deviation(self, w):
        """
        Return ``(e' (n,), e (n,) or None)`` of the certified objective; ``w.ll`` filled.

        The deviation bound of the curve from its chords is ``h^2/8 max|c''|``; ``c''`` is
        piecewise linear in t, so its norm peaks at a knot. ``(r + e)^2 <= r^2 + 2 r e'`` for
        every ``r >= r_min``, with ``e' = e + e^2 / (2 r_min)``; ``e`` is returned with squares.
        """
        e2 = np.maximum.reduce(w.c2, axis=0)  # (n,) e^2
        dev = np.sqrt(e2)
        e = dev.copy() if self.num_squares else None
        e2 *= self._circles.half_inv_r_min
        dev += e2
        np.maximum(w.e_lo, w.e_hi, out=w.ll)  # (M, n) (longer half chord)^2
        return dev, e

    @property
    def stackable(self) -> bool:
        """
        Whether a :class:`~mpa_planner.core.window_stack.WindowStack` may evaluate it.

        Certified, by pairs, and without circles: its terms are its linear maps and the map's
        squares (:class:`~mpa_planner.core.square_terms.SquareTerms`) only.
        """
        return self.certified and self.use_pairs and self._paired is None

    def _workspace(self, n: int) -> Workspace:
        """Return this thread's buffers for ``n`` agents (a few sizes kept)."""
        spaces = getattr(self._local, "spaces", None)
        if spaces is None:
            spaces = self._local.spaces = {}
        w = spaces.get(n)
        if w is None:
            if len(spaces) >= 4:
                spaces.pop(next(iter(spaces)))
            w = spaces[n] = Workspace(self.layout, self.num_interpolation_points,
                                      self.num_middle_points, self.certified,
                                      self._dense.count, n)
        return w

    # ----------------------------------------------------------------- private
    def _traversal_terms(self, w, n: int) -> np.ndarray:
        """
        ``(n,)`` ``integral of f^power ds`` (``costs``' integrand) along each agent's polyline.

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
        if self._paired is not None:
            v, knot_in = self._paired.terms(z, ll, dev, ms, n)
            violation += v
            inside |= knot_in
        if self._squares is not None:
            v, knot_in = self._squares.terms(z, ll, e, ms, n, m)
            violation += v
            inside |= knot_in
        return self._finish(length, violation, inside)


def _checked(objective, penalty, margin, cost_weight, costs):
    """Return ``(penalty, margin, cost_weight)`` as floats, each checked (InvalidValueError)."""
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
    return penalty, margin, cost_weight


def _basis(num_middle_points, num_interpolation_points, knots_t, end_tangents):
    """Return the spline basis; its ValueError as an InvalidValueError naming the field."""
    try:
        return spline_basis(int(num_middle_points), int(num_interpolation_points), knots_t,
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
