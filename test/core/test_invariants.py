"""
Guarantees a one-line slip would break, each checked against an independent fact.

Each test names the guarantee it protects; the facts are brute force over the map's own cells,
closed-form geometry, or dense sampling, never the planner's model of them.
"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from mpa_planner.core import Scene, evaluate, map_from_grid, plan, scene_from_grid
from mpa_planner.core.optimizers import minimize_mpa


def _segment_square_distance(a, b, lo, hi):
    """Return the distance ``(S, Q)`` of segments ``a``-``b`` ``(S, 2)`` to boxes ``(Q, 2)``."""
    # the distance of a segment to a convex box is convex along the segment: a fine ternary
    # search is exact to ~1e-12 here
    t0, t1 = np.zeros((len(a), len(lo))), np.ones((len(a), len(lo)))

    def dist(t):
        p = a[:, None, :] + t[..., None] * (b - a)[:, None, :]
        q = np.maximum(np.maximum(lo[None] - p, p - hi[None]), 0.0)
        return np.hypot(q[..., 0], q[..., 1])
    for _ in range(80):
        m1, m2 = t0 + (t1 - t0) / 3, t1 - (t1 - t0) / 3
        left = dist(m1) <= dist(m2)
        t1 = np.where(left, m2, t1)
        t0 = np.where(left, t0, m1)
    return np.minimum(np.minimum(dist(t0), dist(np.zeros_like(t0))), dist(np.ones_like(t0)))


def _curve(r, sc, t):
    """Return the result's curve at ``t`` ``(T, 2)``: scipy's not-a-knot spline of its knots."""
    knots = np.vstack([sc.start, r.middle_points, sc.goal])
    return CubicSpline(r.knots_t, knots, bc_type="not-a-knot")(t)


def _path_cell_clearance(path, occupied, res):
    rows, cols = np.nonzero(occupied)
    lo = np.column_stack([cols * res, rows * res]).astype(float)
    return float(_segment_square_distance(path[:-1], path[1:], lo, lo + res).min())


def test_every_occupied_cell_with_a_free_4_neighbour_is_exposed():
    # the certificate tests only exposed squares: one missing would let a path through its side
    rng = np.random.default_rng(5)
    occ = rng.random((30, 40)) < 0.35
    g = map_from_grid(np.where(occ, 100, 0), 0.1)
    want = set()
    for i, j in zip(*np.nonzero(occ)):
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            ii, jj = i + di, j + dj
            if 0 <= ii < occ.shape[0] and 0 <= jj < occ.shape[1] and not occ[ii, jj]:
                want.add((round((j + 0.5) * 0.1, 9), round((i + 0.5) * 0.1, 9)))
    sq = g.exposed_squares()
    got = {(round(x, 9), round(y, 9)) for x, y in sq[:, :2]}
    assert got == want and np.all(sq[:, 2] == pytest.approx(0.05))


def test_a_cell_at_exactly_the_threshold_is_occupied():
    data = np.array([[64, 65, 66, -1]])
    g = map_from_grid(data, 1.0, occupied_threshold=65)
    assert g.occupied.tolist() == [[False, True, True, True]]
    g = map_from_grid(data, 1.0, occupied_threshold=65, unknown_is_occupied=False)
    assert g.occupied.tolist() == [[False, True, True, False]]


def _excursion_scene():
    return Scene((1.0, 9.0), (9.0, 9.0), [(5.0, 2.0, 0.5)], bounds=((0.0, 10.0), (0.0, 10.0)))


def test_a_curve_leaving_the_bounds_by_a_millimetre_is_not_certified():
    # the curve between its samples: a 1 mm excursion out of the bounds, where no sample is out
    sc = _excursion_scene()

    def top(h):
        r = evaluate(sc, [(3.0, h), (7.0, h)], num_interpolation_points=4)
        return float(_curve(r, sc, np.linspace(0.0, 1.0, 20001))[:, 1].max())
    lo, hi = 9.0, 10.0  # the middle points' height at which the curve peaks 1 mm above y = 10
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if top(mid) < 10.001 else (lo, mid)
    h = 0.5 * (lo + hi)
    assert top(h) == pytest.approx(10.001, abs=1e-6)
    coarse = evaluate(sc, [(3.0, h), (7.0, h)], num_interpolation_points=4)
    assert _curve(coarse, sc, np.linspace(0.0, 1.0, 4))[:, 1].max() <= 10.0  # no sample is out
    assert not coarse.feasible and coarse.violation > 0
    inside = evaluate(sc, [(3.0, h - 0.01), (7.0, h - 0.01)], num_interpolation_points=4)
    assert top(h - 0.01) < 10.0 and inside.feasible  # and a curve inside is not refused


@pytest.mark.parametrize("r", [0.02, 0.05, 0.1, 0.2])
def test_a_curve_between_samples_through_a_small_circle_is_a_violation(r):
    # a straight path sampled 2 m apart; a circle on it halfway between two samples
    sc = Scene((0.0, 0.0), (10.0, 0.0), [(5.0, 0.0, r)], bounds=((-1.0, 11.0), (-3.0, 3.0)))
    mid = [(2.5, 0.0), (7.5, 0.0)]
    res = evaluate(sc, mid, num_interpolation_points=6)
    at = _curve(res, sc, np.linspace(0.0, 1.0, 6))  # its samples
    assert np.all(np.hypot(at[:, 0] - 5.0, at[:, 1]) > r)  # none inside
    dense = _curve(res, sc, np.linspace(0.0, 1.0, 10001))
    assert np.min(np.hypot(dense[:, 0] - 5.0, dense[:, 1])) < r  # the curve goes through it
    assert res.violation > 0 and not res.feasible
    side = evaluate(sc, [(2.5, 1.0), (7.5, 1.0)], num_interpolation_points=6)
    assert side.feasible  # a curve that passes by (bulging 1 m) is not refused


@pytest.mark.parametrize("spacing", [0.05, 0.3, 1.0, 10.0])
def test_success_keeps_the_margin_for_any_path_spacing(spacing):
    # the published poses, joined by straight lines, keep the margin to the cells themselves
    data = np.zeros((40, 40), dtype=np.int8)
    data[8:32, 20] = 100
    data[20, 5:20] = 100
    res_m, margin = 0.05, 0.1
    sc = scene_from_grid(data, res_m, start=(0.4, 1.6), goal=(1.6, 0.4))
    r = plan(sc, margin=margin, seed=3, path_spacing=spacing)
    assert r.success
    assert _path_cell_clearance(np.asarray(r.path), data >= 65, res_m) >= margin - 1e-9


@pytest.mark.parametrize("agents", [5, 6, 7])
def test_mpa_keeps_every_agent_for_odd_and_even_counts(agents):
    # the phases split the population in halves: an odd count must not drop or double an agent
    calls = []

    def fun(X):
        calls.append(len(X))
        return np.sum((X - 0.3) ** 2, axis=1)
    res = minimize_mpa(fun, np.zeros(2), np.ones(2), num_agents=agents, max_iterations=9, seed=1)
    assert set(calls) == {agents} and res.nfev == sum(calls)
    assert res.fun < 0.05


@pytest.mark.parametrize("r", [0.02, 0.05, 0.1, 0.2])
def test_a_curve_bulging_into_a_small_circle_is_a_violation(r):
    # two samples (start, goal): their chord passes 1 m from the circle, the curve through it;
    # only the curve's deviation from its chords (the certificate's curvature term) can see it
    bounds = ((-1.0, 11.0), (-3.0, 3.0))
    mid = [(10 / 3, 1.0), (20 / 3, 1.0)]
    free = evaluate(Scene((0.0, 0.0), (10.0, 0.0), [], bounds=bounds), mid,
                    num_interpolation_points=2)
    apex = _curve(free, Scene((0.0, 0.0), (10.0, 0.0), [], bounds=bounds), [0.5])[0]
    assert apex[1] > 1.0  # the bulge, far from the chord y = 0
    sc = Scene((0.0, 0.0), (10.0, 0.0), [(apex[0], apex[1], r)], bounds=bounds)
    res = evaluate(sc, mid, num_interpolation_points=2)
    assert res.violation > 0 and not res.feasible
