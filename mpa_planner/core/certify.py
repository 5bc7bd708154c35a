"""
The final certificate of a plan's curve, and the path published from it.

:func:`curve_result` proves the clearance of the continuous spline (``spline_clearance``) and
that it stays inside the bounds (its exact extent), then samples the published path and checks
that polyline exactly; :func:`build_result` does so for middle points measured by a
:class:`~mpa_planner.core.objective.PathCost`.
"""

from __future__ import annotations

import numpy as np

from .geometry import (cubic_at, piece_coefficients, polyline_clearance, spline_clearance,
                       spline_extent)
from .result import PlanResult, PlanStatus

__all__ = ["build_result", "curve_result", "spline_at"]

#: path_spacing: the arc length is measured on this many samples per spline piece; a spacing
#: whose chords cut a corner of the margin is halved up to this many times
SPACING_FINE = 64
SPACING_HALVINGS = 3


def build_result(scene, cost, x, **kw) -> PlanResult:
    """Return the PlanResult of middle points ``x`` ``(2N,)`` measured by ``cost``."""
    terms = cost.terms(np.asarray(x, float)[None, :])
    coef = piece_coefficients(cost.basis, cost.knot_vector(x))
    return curve_result(
        scene, coef, cost.basis.knots_t, cost.samples(np.asarray(x, float)[None, :])[0], x,
        length=float(terms.length[0]), cost=float(terms.cost[0]),
        violation=float(terms.violation[0]), objective=cost.objective,
        margin=cost.margin if kw.get("margin") is None else kw.pop("margin"), **kw)


def curve_result(scene, coef, knots_t, samples, x, *, length, cost, violation, objective, margin,
                 history, evaluations, iterations, wall_time, seed, algorithm,
                 status=PlanStatus.OK, message="", settings=None, path_density=2,
                 path_spacing=None) -> PlanResult:
    """
    Return the PlanResult of the spline (piece coefficients ``coef`` ``(4, P)``, ``knots_t``).

    ``samples`` ``(M,)`` complex: its M samples (the certified polyline); the clearance is
    certified here on the continuous curve, and the published path checked exactly.
    """
    lower, in_bounds = _certify(scene, coef, knots_t)
    feasible = bool(np.isfinite(cost)) and lower >= margin and in_bounds
    path, path_clr = _published_path(scene, coef, knots_t, samples, margin, feasible,
                                     path_density, path_spacing)
    return PlanResult(
        length=float(length), cost=float(cost), violation=float(violation),
        feasible=bool(feasible), min_clearance=float(lower),
        middle_points=np.asarray(x, float).reshape(-1, 2).copy(), path=path,
        path_clearance=float(path_clr), inside_bounds=bool(in_bounds),
        history=np.asarray(history, float), evaluations=int(evaluations),
        iterations=int(iterations), wall_time=float(wall_time), seed=seed, algorithm=algorithm,
        objective=objective, margin=float(margin), status=status, message=message,
        settings=dict(settings or {}), knots_t=np.array(knots_t, float),
        traversal_cost=scene.costs.integral(path) if scene.costs is not None else 0.0,
    )


def _certify(scene, coef, knots_t) -> tuple[float, bool]:
    """Return ``(certified clearance m, inside the bounds)`` of the whole spline."""
    clr = spline_clearance(coef, knots_t, scene.obstacle_array, squares=scene.square_array,
                           grid=scene.grid)
    (ex0, ex1), (ey0, ey1) = spline_extent(coef, knots_t)
    (bx0, bx1), (by0, by1) = scene.bounds
    tol = 1e-9 * max(1.0, abs(bx0), abs(bx1), abs(by0), abs(by1))
    in_bounds = ex0 >= bx0 - tol and ex1 <= bx1 + tol and ey0 >= by0 - tol and ey1 <= by1 + tol
    return float(clr.lower), bool(in_bounds)


def _published_path(scene, coef, knots_t, samples, margin, feasible, path_density,
                    path_spacing) -> tuple[np.ndarray, float]:
    """
    Return ``(path (K, 2), its exact clearance)``: the poses published from the spline.

    The M samples refined ``path_density`` times; if that polyline cuts a corner of the margin,
    the certified M-point one. With ``path_spacing`` (m): poses that far apart along the curve,
    kept when they keep the margin (or nothing does).
    """
    obs, sq = scene.obstacle_array, scene.square_array
    t = np.linspace(0.0, 1.0, (len(samples) - 1) * path_density + 1)
    dense = spline_at(coef, knots_t, t)
    path_clr, _ = polyline_clearance(dense, obs, squares=sq, grid=scene.grid)
    if feasible and path_clr < margin:
        coarse_clr, _ = polyline_clearance(samples, obs, squares=sq, grid=scene.grid)
        if coarse_clr > path_clr:
            dense, path_clr = samples, coarse_clr
    if path_spacing:
        spaced, spaced_clr = _spaced_path(coef, knots_t, path_spacing, obs, sq, margin, scene.grid)
        if spaced_clr >= margin or not feasible:
            dense, path_clr = spaced, spaced_clr
    path = np.column_stack([dense.real, dense.imag])
    path[0], path[-1] = scene.start, scene.goal
    return path, float(path_clr)


def spline_at(coef: np.ndarray, knots_t: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Return the spline (piece coefficients ``(4, P)``, knots ``(P + 1,)``) at ``t`` (complex)."""
    piece = np.clip(np.searchsorted(knots_t, t, side="right") - 1, 0, len(knots_t) - 2)
    return cubic_at(coef, piece, t - knots_t[piece])


def _spaced_path(coef, knots_t, spacing: float, obs, squares, margin: float, grid=None):
    """
    Return ``(points, clearance)``: the spline at about ``spacing`` m of arc length apart.

    The points are equally spaced along a fine sampling of the curve (chords at most ``spacing``
    long); ``clearance`` is the exact clearance of their polyline. Where a chord cuts a corner of
    the margin, up to SPACING_HALVINGS finer spacings are tried.
    """
    fine_t = np.linspace(0.0, 1.0, SPACING_FINE * (len(knots_t) - 1) + 1)
    fine = spline_at(coef, knots_t, fine_t)
    arc = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(fine)))])
    best = None
    for k in range(SPACING_HALVINGS + 1):
        n = max(2, int(np.ceil(arc[-1] / (spacing / 2**k))) + 1)
        t = np.interp(np.linspace(0.0, arc[-1], n), arc, fine_t)
        t[0], t[-1] = 0.0, 1.0
        pts = spline_at(coef, knots_t, t)
        clr, _ = polyline_clearance(pts, obs, squares=squares, grid=grid)
        if best is None or clr > best[1]:
            best = (pts, float(clr))
        if clr >= margin:
            break
    return best
