"""
The paper's path model as fixed linear maps.

The path is the cubic spline through ``[start, p1, ..., pN, goal]`` over the
uniform parameter ``t = linspace(0, 1, N + 2)`` with not-a-knot end conditions
(MATLAB's ``spline``), sampled at ``M`` uniform parameter values; or, for a window of
a longer spline (:mod:`~mpa_planner.core.windows`), clamped: the first derivatives at both
ends are given. Other fixed
knot parameters (increasing from 0 to 1) may be given: the planner takes them
from the chord lengths of a route seed on maps, so that a spline through a
route with long legs and tight turns does not overshoot; the maps stay fixed
for the whole optimisation. A spline is
linear in its knot values, so every quantity needed here is a fixed matrix
applied to the knots, and a whole population of paths is interpolated with a
single matrix product.

Points are handled as complex numbers ``x + 1j*y`` throughout the core: a
population of middle points ``(n, 2N)`` laid out ``[x1, y1, x2, y2, ...]`` is
viewed without copying as ``(n, N)`` complex.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.interpolate import CubicSpline

__all__ = ["SplineBasis", "spline_basis"]


class SplineBasis:
    """
    Linear maps from knots ``(N + 2,)`` to samples and derivatives.

    Attributes (``K = N + 2`` knots, ``M`` samples, ``P = N + 1`` pieces; the maps have
    ``C = K`` columns, and one more for each end in ``clamped`` (start, goal): it takes the first
    derivative dc/dt given there; the other ends are not-a-knot):

    - ``knots_t`` ``(K,)``: knot parameters, ``linspace(0, 1, K)`` unless given.
    - ``samples_t`` ``(M,)``: sample parameters ``linspace(0, 1, M)``.
    - ``values`` ``(M, C)``: spline values at the samples.
    - ``second_at_knots`` ``(K, C)``: second derivative d²c/dt² at the knots.
    - ``coefficients`` ``(4, P, C)``: per-piece power-basis coefficients in the
      local variable ``u = t - knots_t[piece]`` (highest power first, as scipy's PPoly).
    """

    def __init__(
        self, num_middle_points: int, num_interpolation_points: int, knots_t=None,
        clamped=(False, False),
    ):
        n = int(num_middle_points)
        m = int(num_interpolation_points)
        if n < 1:
            raise ValueError(f"num_middle_points={num_middle_points!r}: must be >= 1")
        if m < 2:
            raise ValueError(f"num_interpolation_points={m!r}: must be >= 2")
        k = n + 2
        self.num_middle_points = n
        self.num_interpolation_points = m
        if knots_t is None:
            self.knots_t = np.linspace(0.0, 1.0, k)
        else:
            self.knots_t = np.asarray(knots_t, dtype=float)
            if (
                self.knots_t.shape != (k,)
                or self.knots_t[0] != 0.0
                or self.knots_t[-1] != 1.0
                or np.any(np.diff(self.knots_t) <= 0)
            ):
                raise ValueError(
                    f"knots_t={knots_t!r}: must increase from 0 to 1 over the N + 2 knots"
                )
        if isinstance(clamped, (bool, np.bool_)):
            clamped = (clamped, clamped)
        self.clamped = tuple(bool(c) for c in clamped)
        self.samples_t = np.linspace(0.0, 1.0, m)
        # a clamped end's derivative takes a column after the knots (a spline is linear in it)
        c = k + sum(self.clamped)
        eye, bc, col = np.eye(k, c), [], k
        for end in self.clamped:
            bc.append((1, np.eye(1, c, col)[0]) if end else "not-a-knot")
            col += end
        cs = CubicSpline(self.knots_t, eye, bc_type=tuple(bc))
        self.values = cs(self.samples_t)  # (M, K)
        self.second_at_knots = cs(self.knots_t, 2)  # (K, K)
        c = np.asarray(cs.c)  # (deg+1, P, K)
        if c.shape[0] < 4:  # low-order fits (few knots)
            c = np.concatenate([np.zeros((4 - c.shape[0],) + c.shape[1:]), c])
        self.coefficients = c
        for arr in (self.knots_t, self.values, self.second_at_knots, self.coefficients):
            arr.setflags(write=False)

    @property
    def num_pieces(self) -> int:
        return self.num_middle_points + 1

    def columns(self, start: complex, middle: np.ndarray, goal: complex, tangents=None):
        """Return the vector ``(C,)`` complex the maps apply to: knots (and end derivatives)."""
        cols = [[start], np.asarray(middle, complex).ravel(), [goal]]
        cols += [[tangents[i]] for i in (0, 1) if self.clamped[i]]
        return np.concatenate(cols)


def spline_basis(
    num_middle_points: int, num_interpolation_points: int, knots_t=None, clamped=(False, False)
) -> SplineBasis:
    """:class:`SplineBasis`, cached for uniform knots (the maps depend only on N and M)."""
    if knots_t is None and not any(np.atleast_1d(clamped)):
        return _uniform_basis(num_middle_points, num_interpolation_points)
    return SplineBasis(num_middle_points, num_interpolation_points, knots_t, clamped)


@lru_cache(maxsize=64)
def _uniform_basis(num_middle_points: int, num_interpolation_points: int) -> SplineBasis:
    return SplineBasis(num_middle_points, num_interpolation_points)
