"""
The paper's path model as fixed linear maps.

The path is the cubic spline through ``[start, p1, ..., pN, goal]`` over the
uniform parameter ``t = linspace(0, 1, N + 2)`` with not-a-knot end conditions
(MATLAB's ``spline``), sampled at ``M`` uniform parameter values. Other fixed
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

    Attributes (``K = N + 2`` knots, ``M`` samples, ``P = N + 1`` pieces):

    - ``knots_t`` ``(K,)``: knot parameters, ``linspace(0, 1, K)`` unless given.
    - ``samples_t`` ``(M,)``: sample parameters ``linspace(0, 1, M)``.
    - ``values`` ``(M, K)``: spline values at the samples.
    - ``second_at_knots`` ``(K, K)``: second derivative d²c/dt² at the knots.
    - ``coefficients`` ``(4, P, K)``: per-piece power-basis coefficients in the
      local variable ``u = t - knots_t[piece]`` (highest power first, as scipy's PPoly).
    """

    def __init__(self, num_middle_points: int, num_interpolation_points: int, knots_t=None):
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
        self.samples_t = np.linspace(0.0, 1.0, m)
        eye = np.eye(k)
        cs = CubicSpline(self.knots_t, eye, bc_type="not-a-knot")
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


def spline_basis(
    num_middle_points: int, num_interpolation_points: int, knots_t=None
) -> SplineBasis:
    """:class:`SplineBasis`, cached for uniform knots (the maps depend only on N and M)."""
    if knots_t is None:
        return _uniform_basis(num_middle_points, num_interpolation_points)
    return SplineBasis(num_middle_points, num_interpolation_points, knots_t)


@lru_cache(maxsize=64)
def _uniform_basis(num_middle_points: int, num_interpolation_points: int) -> SplineBasis:
    return SplineBasis(num_middle_points, num_interpolation_points)
