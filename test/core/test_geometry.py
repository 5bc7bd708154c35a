"""Spline map, exact clearances and the circumscribed circle against independent computations."""

import itertools

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from mpa_planner.core import CircleObstacle, minimum_enclosing_circle
from mpa_planner.core.geometry import piece_coefficients, polyline_clearance, spline_clearance
from mpa_planner.core.spline import SplineBasis


@pytest.mark.parametrize("n_mid,m", [(1, 7), (2, 50), (4, 100), (6, 33), (12, 100), (12, 10)])
def test_spline_map_matches_scipy_cubicspline(n_mid, m):
    rng = np.random.default_rng(n_mid * 100 + m)
    knots = rng.uniform(-10, 10, (n_mid + 2, 2))
    basis = SplineBasis(n_mid, m)
    t = np.linspace(0, 1, n_mid + 2)
    ref = CubicSpline(t, knots, bc_type="not-a-knot")(np.linspace(0, 1, m))
    np.testing.assert_allclose(basis.values @ knots, ref, rtol=0, atol=1e-11)
    # second derivative at the knots, and per-piece coefficients
    np.testing.assert_allclose(
        basis.second_at_knots @ knots, CubicSpline(t, knots, bc_type="not-a-knot")(t, 2), atol=1e-9
    )


def test_spline_reproduces_straight_line_with_uniform_speed():
    basis = SplineBasis(4, 11)
    knots = np.linspace(0, 1, 6)[:, None] * np.array([[4.0, 2.0]])
    np.testing.assert_allclose(
        basis.values @ knots, np.linspace(0, 1, 11)[:, None] * [[4.0, 2.0]], atol=1e-12
    )


def _dense_clearance(knots, obstacles, samples=400001):
    t = np.linspace(0, 1, samples)
    pts = CubicSpline(np.linspace(0, 1, len(knots)), knots, bc_type="not-a-knot")(t)
    d = np.hypot(pts[:, None, 0] - obstacles[None, :, 0], pts[:, None, 1] - obstacles[None, :, 1])
    return float(np.min(d - obstacles[None, :, 2]))


@pytest.mark.parametrize("case", range(8))
def test_spline_clearance_brackets_brute_force(case):
    rng = np.random.default_rng(case)
    n_mid = int(rng.integers(1, 7))
    knots = rng.uniform(-5, 5, (n_mid + 2, 2))
    obstacles = np.column_stack([rng.uniform(-5, 5, (6, 2)), rng.uniform(0.2, 2.0, 6)])
    basis = SplineBasis(n_mid, 100)
    clr = spline_clearance(
        piece_coefficients(basis, knots[:, 0] + 1j * knots[:, 1]), basis.knots_t, obstacles
    )
    dense = _dense_clearance(knots, obstacles)
    assert clr.lower <= dense + 1e-12  # a certified lower bound
    assert clr.upper - clr.lower <= 1e-9
    assert dense - clr.lower < 1e-6  # and tight: dense sampling only overestimates


def test_spline_clearance_tangent_circle_closed_form():
    # straight path y = 0 from (0,0) to (4,0); circle centre (2, 1.5), r = 1 -> clearance 0.5
    basis = SplineBasis(4, 100)
    knots = np.linspace(0, 4, 6) + 0j
    clr = spline_clearance(
        piece_coefficients(basis, knots), basis.knots_t, np.array([[2.0, 1.5, 1.0]])
    )
    assert clr.lower == pytest.approx(0.5, abs=1e-9)
    assert clr.t == pytest.approx(0.5, abs=1e-6)


def test_polyline_clearance_closed_form():
    pts = np.array([0, 4, 4 + 4j])  # (0,0) -> (4,0) -> (4,4)
    obs = np.array([[2.0, -1.0, 0.5], [6.0, 2.0, 1.0], [5.0, -1.0, 0.1]])
    clr, per_seg = polyline_clearance(pts, obs)
    # segment 1 to circle 0: 1 - 0.5 = 0.5; segment 2 to circle 1: 2 - 1 = 1; corner to circle 2:
    # sqrt(2) - 0.1
    np.testing.assert_allclose(per_seg, [0.5, 1.0], atol=1e-12)
    assert clr == pytest.approx(0.5)


@pytest.mark.parametrize("case", range(4))
def test_clearances_with_many_circles_match_brute_force(case):
    # above 64 circles the clearances check only the circles a k-d tree finds near the path
    rng = np.random.default_rng(40 + case)
    obstacles = np.column_stack(
        [rng.uniform(-6, 6, (400, 2)), rng.uniform(0.02, 0.6 if case % 2 else 0.1, 400)]
    )
    knots = rng.uniform(-4, 4, (6, 2))
    basis = SplineBasis(4, 100)
    clr = spline_clearance(
        piece_coefficients(basis, knots[:, 0] + 1j * knots[:, 1]), basis.knots_t, obstacles
    )
    dense = _dense_clearance(knots, obstacles, samples=100001)
    assert clr.lower <= dense + 1e-12 and dense - clr.lower < 1e-5
    # polyline: the minimum and the sign of every segment as a check of all 400 circles
    pts = CubicSpline(np.linspace(0, 1, 6), knots, bc_type="not-a-knot")(np.linspace(0, 1, 60))
    z = pts[:, 0] + 1j * pts[:, 1]
    a, b = z[:-1, None], z[1:, None]
    e, w = b - a, obstacles[:, 0] + 1j * obstacles[:, 1] - a
    tau = np.clip((w.real * e.real + w.imag * e.imag) / np.abs(e) ** 2, 0, 1)
    brute = np.min(np.abs(w - tau * e) - obstacles[:, 2], axis=1)
    got, per_seg = polyline_clearance(z, obstacles)
    assert got == pytest.approx(brute.min(), abs=1e-12)
    np.testing.assert_array_equal(per_seg < 0, brute < 0)
    assert np.all(per_seg >= brute - 1e-12)


def _brute_enclosing(points):
    best = None
    pts = np.asarray(points, float)
    cands = []
    for a, b in itertools.combinations(pts, 2):
        cands.append(((a + b) / 2, np.hypot(*(a - b)) / 2))
    for a, b, c in itertools.combinations(pts, 3):
        m = np.array([[b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]]) * 2
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        rhs = np.array([b @ b - a @ a, c @ c - a @ a])
        ctr = np.linalg.solve(m, rhs)
        cands.append((ctr, np.hypot(*(a - ctr))))
    for ctr, r in cands:
        if np.all(np.hypot(*(pts - ctr).T) <= r + 1e-9) and (best is None or r < best[1]):
            best = (ctr, r)
    return best


def test_minimum_enclosing_circle_square_and_obtuse_triangle():
    (cx, cy), r = minimum_enclosing_circle([(0, 0), (2, 0), (2, 2), (0, 2)])
    assert (cx, cy) == pytest.approx((1, 1)) and r == pytest.approx(np.sqrt(2))
    (cx, cy), r = minimum_enclosing_circle(
        [(0, 0), (4, 0), (2, 0.5)]
    )  # obtuse: diameter of the long side
    assert (cx, cy) == pytest.approx((2, 0)) and r == pytest.approx(2)


@pytest.mark.parametrize("case", range(10))
def test_minimum_enclosing_circle_matches_brute_force(case):
    rng = np.random.default_rng(case)
    pts = rng.normal(size=(int(rng.integers(3, 9)), 2)) * rng.uniform(0.1, 5)
    (cx, cy), r = minimum_enclosing_circle(pts)
    ctr, rb = _brute_enclosing(pts)
    assert r == pytest.approx(rb, rel=1e-9)
    assert (cx, cy) == pytest.approx(tuple(ctr), abs=1e-7)


def test_circle_obstacle_from_polygon():
    ob = CircleObstacle.from_polygon([(1, 1), (3, 1), (3, 3), (1, 3)])
    assert (ob.x, ob.y, ob.r) == pytest.approx((2, 2, np.sqrt(2)))


@pytest.mark.parametrize("kind", ["circles", "squares"])
def test_clearance_with_thousands_of_obstacles_near_the_curve_matches_brute_force(kind):
    # thousands of obstacles within reach of the curve: the first pass goes by a k-d tree
    rng = np.random.default_rng(5)
    knots = np.array([[-5.0, -4.0], [-2.0, 3.0], [1.0, -2.0], [3.0, 4.0], [5.0, 0.0]])
    basis = SplineBasis(3, 100)
    coef = piece_coefficients(basis, knots[:, 0] + 1j * knots[:, 1])
    t = np.linspace(0.0, 1.0, 200001)
    curve = CubicSpline(np.linspace(0, 1, 5), knots, bc_type="not-a-knot")(t)
    centres = curve[rng.integers(len(t), size=3000)] + rng.normal(0.0, 0.6, (3000, 2))
    h = rng.uniform(0.01, 0.05, 3000)
    obs = np.column_stack([centres, h])
    if kind == "circles":
        far = np.min(np.hypot(*(curve[::50, None, :] - centres[None]).T), axis=1) > h
        obs = obs[far]
        clr = spline_clearance(coef, basis.knots_t, obs)
        z = curve[:, 0] + 1j * curve[:, 1]
        dense = min(np.min(np.abs(z[i::1000, None] - (obs[:, 0] + 1j * obs[:, 1])) - obs[:, 2])
                    for i in range(1000))
    else:
        clr = spline_clearance(coef, basis.knots_t, np.zeros((0, 3)), squares=obs)
        dx = np.abs(curve[::20, None, 0] - obs[None, :, 0]) - obs[None, :, 2]
        dy = np.abs(curve[::20, None, 1] - obs[None, :, 1]) - obs[None, :, 2]
        out = np.hypot(np.maximum(dx, 0), np.maximum(dy, 0))
        dense = float(np.min(np.where((dx < 0) & (dy < 0), np.maximum(dx, dy), out)))
    assert len(obs) > 256
    assert clr.lower <= dense + 1e-12 and dense - clr.lower < 1e-3


def test_clearance_pruned_by_a_map_lattice_equals_every_square_checked():
    # a map's lattice bounds skip the parts of a path that cannot hold the minimum: the
    # clearances stay those found against every exposed square, also for paths through walls
    from mpa_planner.core import map_from_grid
    from mpa_planner.core.geometry import segment_box_distances

    rng = np.random.default_rng(11)
    occ = rng.random((60, 80)) < 0.08
    occ[30, 10:70] = True  # a long wall
    grid = map_from_grid(np.where(occ, 100, 0), 0.05, (-1.0, 0.5))
    sq = grid.exposed_squares()
    c = sq[:, 0] + 1j * sq[:, 1]
    basis = SplineBasis(5, 60)
    for trial in range(12):
        knots = np.column_stack([rng.uniform(-1.0, 3.0, 7), rng.uniform(0.5, 3.5, 7)])
        coef = piece_coefficients(basis, knots[:, 0] + 1j * knots[:, 1])
        plain = spline_clearance(coef, basis.knots_t, np.zeros((0, 3)), squares=sq)
        pruned = spline_clearance(coef, basis.knots_t, np.zeros((0, 3)), squares=sq, grid=grid)
        assert pruned.lower == pytest.approx(plain.lower, abs=1e-9)
        assert pruned.upper == pytest.approx(plain.upper, abs=1e-9)
        z = basis.values @ (knots[:, 0] + 1j * knots[:, 1])
        brute = float(np.min(segment_box_distances(z[:-1, None] - c, z[1:, None] - c, sq[:, 2])))
        got, per_seg = polyline_clearance(z, np.zeros((0, 3)), squares=sq, grid=grid)
        assert got == pytest.approx(brute, abs=1e-12)
        assert np.all(per_seg >= got)
