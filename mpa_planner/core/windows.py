"""
Windowed optimisation of a long route's spline: bounded sub-problems, one C2 curve.

A winding grid route pins its spline with hundreds of middle points. One population method over
all of them costs far more than the route grows (an evaluation is ``M x N``, and the iterations
needed grow with ``N``). Here the middle points are optimised at most :data:`WINDOW_CORE` at a
time, window after window from start to goal, so work and memory grow with the route. Windows
that share no point (every other one) are optimised side by side on routes of at least
:data:`STACKED_FROM` windows, up to :data:`STACK_WINDOWS` at once (:func:`window_stacks`,
:mod:`~mpa_planner.core.window_stack`): one evaluation of all of them instead of one each.

There are no joins: the curve is always the one not-a-knot cubic spline through start, every
middle point and goal over the route's chord-length knots (C2 everywhere by construction). A
window's sub-problem is the part of that spline over its points and :data:`WINDOW_CONTEXT`
fixed knots on each side, as the cubic spline through those knots clamped to the whole spline's
first derivatives at the ends of that stretch (not-a-knot where the stretch reaches start or
goal, as the whole spline is there). While the window's points sit where the whole spline has
them, that is exactly the whole spline; as they move, the whole spline's derivatives at the
stretch's ends move by about ``(2 - sqrt 3)^context`` of the move (a cubic spline's response to
one knot decays by that factor a knot), which the planning slack absorbs. The sweep's result is
certified on the whole spline, like any plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

__all__ = ["WINDOW_CORE", "WINDOW_CONTEXT", "STACK_WINDOWS", "STACKED_FROM", "Window",
           "windows_for", "window_stacks", "whole_spline", "Sweep", "WholeCurve", "Pinned"]

#: middle points a window moves; routes with at most WINDOWED_ABOVE are optimised whole
WINDOW_CORE = 12
#: knots on each side of a window's points that its sub-spline also passes through, fixed (the
#: last of them is the sub-spline's end)
WINDOW_CONTEXT = 4
#: routes pinned by more middle points than this are optimised in windows
WINDOWED_ABOVE = 24
#: windows optimised at once (:func:`window_stacks`) at most
STACK_WINDOWS = 32
#: a route of fewer windows runs them one at a time: stacks of 2-3 windows (a Nav2 warehouse
#: costmap's routes have 3-6) saved nothing in-process, and in the node under the Nav2 soak's
#: load they had a longer tail (10 minutes each, back to back: goal-to-result p99 1.64x against
#: 1.50x the same plans in-process, 85 against 0 goal acceptances over 20 ms; why is not known)
STACKED_FROM = 8


@dataclass(frozen=True)
class Window:
    """
    One sub-problem: knots ``lo..hi`` (indices into ``[start, p1, ..., pN, goal]``).

    ``a..b-1`` are the knots it moves (middle points), the others of ``lo..hi`` are fixed.
    """

    lo: int
    a: int
    b: int
    hi: int


def windows_for(num_middle_points: int, core: int = WINDOW_CORE,
                context: int = WINDOW_CONTEXT) -> list[Window]:
    """Windows of at most ``core`` consecutive middle points covering all, start to goal."""
    n = int(num_middle_points)
    count = max(1, -(-n // core))
    edges = np.linspace(1, n + 1, count + 1).round().astype(int)  # even sizes
    return [Window(max(0, int(a) - context), int(a), int(b), min(n + 1, int(b) - 1 + context))
            for a, b in zip(edges[:-1], edges[1:])]


def window_stacks(count: int, size: int = STACK_WINDOWS) -> list[list[int]]:
    """
    Return the order in which ``count`` windows run: groups of window indices run at once.

    Every other window of a run of ``2 size`` consecutive ones, then the ones between them: the
    windows of a group move disjoint points, and none of them is in another's context (a
    window's context reaches WINDOW_CONTEXT < WINDOW_CORE knots beyond its points). Each run of
    windows is done before the next starts, so a sweep stopped by its clock has optimised the
    route from the start on.
    """
    out = []
    for a in range(0, int(count), 2 * size):
        b = min(int(count), a + 2 * size)
        out += [g for g in (list(range(a, b, 2)), list(range(a + 1, b, 2))) if g]
    return out


def whole_spline(knots_t: np.ndarray, knots: np.ndarray) -> CubicSpline:
    """Return the not-a-knot cubic spline through ``knots`` ``(K,)`` complex at ``knots_t``."""
    return CubicSpline(knots_t, knots, bc_type="not-a-knot")


@dataclass(frozen=True)
class WholeCurve:
    """What a windowed plan's ``best_x`` ``(2N,)`` means: the whole spline, sampled ``M`` times."""

    scene: object
    knots_t: np.ndarray
    num_interpolation_points: int

    def length_of(self, x) -> float:
        """Length (m) of the ``M``-point polyline of middle points ``x`` (thread-safe)."""
        x = np.asarray(x, float)
        knots = np.r_[complex(*self.scene.start), x[0::2] + 1j * x[1::2],
                      complex(*self.scene.goal)]
        z = whole_spline(self.knots_t, knots)(np.linspace(0.0, 1.0,
                                                          self.num_interpolation_points))
        return float(np.abs(np.diff(z)).sum())


class Sweep:
    """
    The state of a windowed optimisation: all knots, and each window's sub-problem.

    ``knots`` ``(K,)`` complex (start, middle points, goal), ``knots_t`` ``(K,)`` their
    parameters, ``num_samples`` the whole curve's M (a window gets its share by parameter).
    """

    def __init__(self, scene, x: np.ndarray, knots_t: np.ndarray, num_samples: int):
        x = np.asarray(x, float).reshape(-1, 2)
        self.scene = scene
        self.knots = np.r_[complex(*scene.start), x[:, 0] + 1j * x[:, 1], complex(*scene.goal)]
        self.knots_t = np.asarray(knots_t, float)
        self.num_samples = int(num_samples)

    @property
    def x(self) -> np.ndarray:
        """Return the middle points ``(2N,)`` as the planner lays them out."""
        mid = self.knots[1:-1]
        return np.column_stack([mid.real, mid.imag]).ravel()

    def problem(self, w: Window, min_per_piece: int, spline=None):
        """
        Return ``(scene, knots_t, samples, tangents, x, fixed)`` of window ``w``'s sub-problem.

        ``scene`` the scene with the stretch's ends as start and goal; ``knots_t`` from 0 to 1;
        ``samples`` its M; ``tangents`` dc/dt at its two ends (None: not-a-knot there);
        ``x`` ``(2 (hi - lo - 1),)`` its middle points now; ``fixed`` a mask of ``x``'s entries
        that stay (the context knots). ``spline``: :meth:`spline` of the knots now, when the
        caller has it (windows of one stack share it).
        """
        t0, t1 = self.knots_t[w.lo], self.knots_t[w.hi]
        span = t1 - t0
        sub_t = (self.knots_t[w.lo:w.hi + 1] - t0) / span
        sub_t[0], sub_t[-1] = 0.0, 1.0
        spline = self.spline() if spline is None else spline
        last = len(self.knots) - 1
        tangents = (None if w.lo == 0 else complex(spline(t0, 1)) * span,
                    None if w.hi == last else complex(spline(t1, 1)) * span)
        pieces = w.hi - w.lo
        samples = max(min_per_piece * pieces + 1, int(np.ceil((self.num_samples - 1) * span)) + 1)
        mid = self.knots[w.lo + 1:w.hi]
        x = np.column_stack([mid.real, mid.imag]).ravel()
        moving = np.arange(w.lo + 1, w.hi)
        fixed = np.repeat((moving < w.a) | (moving >= w.b), 2)
        sc = self.scene.with_ends(
            (self.knots[w.lo].real, self.knots[w.lo].imag),
            (self.knots[w.hi].real, self.knots[w.hi].imag),
        )
        return sc, sub_t, samples, tangents, x, fixed

    def spline(self) -> CubicSpline:
        """Return the whole spline through the knots now."""
        return whole_spline(self.knots_t, self.knots)

    def accept(self, w: Window, x: np.ndarray) -> None:
        """Take window ``w``'s middle points ``x`` (its layout of :meth:`problem`)."""
        x = np.asarray(x, float)
        self.knots[w.lo + 1:w.hi] = x[0::2] + 1j * x[1::2]


class Pinned:
    """
    A cost over some entries of its decision vector, the others pinned.

    ``cost(X (n, d)) -> (n,)`` with ``lower``, ``upper``; ``x`` ``(d,)`` the pinned values;
    ``fixed`` ``(d,)`` bool. Calls take ``(n, f)`` (``f`` free entries) and :meth:`full` maps
    one back.
    """

    def __init__(self, cost, x: np.ndarray, fixed: np.ndarray):
        self.cost = cost
        self._x = np.asarray(x, float).copy()
        self._free = np.flatnonzero(~np.asarray(fixed, bool))
        self.lower = cost.lower[self._free]
        self.upper = cost.upper[self._free]
        self.dim = len(self._free)

    def full(self, xf: np.ndarray) -> np.ndarray:
        """Return the whole decision vector ``(d,)`` with the free entries ``xf`` ``(f,)``."""
        out = self._x.copy()
        out[self._free] = xf
        return out

    def free(self, x: np.ndarray) -> np.ndarray:
        """Return the free entries ``(f,)`` of a whole decision vector ``x`` ``(d,)``."""
        return np.asarray(x, float)[self._free]

    def _whole(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, float))
        out = np.broadcast_to(self._x, (len(X), len(self._x))).copy()
        out[:, self._free] = X
        return out

    def terms(self, X):
        """Return the cost's :meth:`~mpa_planner.core.objective.PathCost.terms` of ``X (n, f)``."""
        return self.cost.terms(self._whole(X))

    def __call__(self, X) -> np.ndarray:
        return self.terms(X).cost
