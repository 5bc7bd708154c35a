"""
Guarantees that a one-line slip would break, checked against facts computed here.

Every certificate is attacked where its bound is nearly tight (an obstacle on the outer side of
a bend, between two samples, few samples, uneven knots); clearances are compared with closed
forms whichever segment or piece is nearest; PSO is replayed loop by loop on the same random
draws; the route seed must be certified; ``feasible`` must mean that the published path keeps
the margin. The curve is rebuilt with scipy's CubicSpline (not the package's spline module) and
its true clearance found by dense sampling refined with a bounded scalar minimisation.
"""

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar

from mpa_planner.core import PathCost, Scene, evaluate, minimize_pso, plan, scene_from_grid, scenes
from mpa_planner.core.geometry import piece_coefficients, polyline_clearance, spline_clearance
from mpa_planner.core.route import find_route
from mpa_planner.core.seeding import middle_points_for, route_guess, seed_points
from mpa_planner.core.shortest_path import shortest_path
from mpa_planner.core.spline import spline_basis
from recording import RecordingGenerator  # the recorder of MPA's reference test too

DENSE = 4001


def curve(start, middle, goal, knots_t=None):
    """Return scipy's not-a-knot cubic spline through start, middle points ``(N, 2)``, goal."""
    pts = np.vstack([start, np.asarray(middle, float).reshape(-1, 2), goal])
    t = np.linspace(0.0, 1.0, len(pts)) if knots_t is None else np.asarray(knots_t, float)
    return CubicSpline(t, pts, bc_type="not-a-knot")


def true_clearance(cs, circle):
    """Return the clearance of the curve ``cs`` (t in [0, 1]) to a circle ``(x, y, r)``."""
    x, y, r = circle
    t = np.linspace(0.0, 1.0, DENSE)
    d = np.hypot(*(cs(t) - (x, y)).T)
    k = int(np.argmin(d))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, DENSE - 1)]
    res = minimize_scalar(lambda s: float(np.hypot(*(cs(s) - (x, y)))), bounds=(lo, hi),
                          method="bounded", options=dict(xatol=1e-13))
    return min(float(d[k]), float(res.fun)) - r


def seg_circle(a, b, c):
    """Return the distance from segment a-b to point c (closed form)."""
    a, b, c = (np.asarray(v, float) for v in (a, b, c))
    ab = b - a
    t = np.clip(np.dot(c - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
    return float(np.hypot(*(a + t * ab - c)))


def path_clearance(path, circles):
    """Return the exact clearance of a polyline ``(K, 2)`` to circles (written here)."""
    segments = list(zip(path[:-1], path[1:]))
    return min(seg_circle(p, q, (x, y)) - r for p, q in segments for x, y, r in circles)


def _bulge_circle(cs, m, rng, margin):
    """
    Return a circle just intruded by the curve where the curve is farthest from its chords.

    Between two of the ``m`` uniform samples, on the side the curve bulges to, at distance
    ``r + margin - delta`` from the curve point: the curve enters the circle grown by the
    margin by ``delta`` (a small fraction of the bulge) there.
    """
    ts = np.linspace(0.0, 1.0, m)
    best = None
    for a, b in zip(ts[:-1], ts[1:]):
        t = np.linspace(a, b, 201)[1:-1]
        p, pa, pb = cs(t), cs(a), cs(b)
        ab = pb - pa
        ll = max(float(np.dot(ab, ab)), 1e-300)
        s = np.clip(((p - pa) @ ab) / ll, 0.0, 1.0)
        off = p - (pa + s[:, None] * ab)
        dev = np.hypot(*off.T)
        k = int(np.argmax(dev))
        if best is None or dev[k] > best[0]:
            best = (dev[k], p[k], off[k] / max(dev[k], 1e-300))
    dev, p, u = best
    r = rng.uniform(2.0, 6.0)  # large against the bulge: the bound's e^2 / 2r part stays small
    delta = rng.uniform(0.02, 0.2) * dev
    c = p + u * (r + margin - delta)
    return (float(c[0]), float(c[1]), float(r)), dev, delta


def test_the_certificate_sees_a_curve_bulging_into_an_obstacle_between_samples():
    rng = np.random.default_rng(7)
    caught = tried = 0
    for trial in range(400):
        n = 1 if trial % 3 == 0 else int(rng.integers(2, 4))  # N = 1: a parabola, c'' constant
        m = int(rng.integers(4, 9))
        start, goal = (0.0, 0.0), (10.0, 0.0)
        mid = np.column_stack([rng.uniform(1.0, 9.0, n), rng.uniform(-4.0, 4.0, n)])
        if trial % 2:
            knots = np.r_[0.0, np.sort(rng.uniform(0.05, 0.95, n)), 1.0]   # uneven knots
        else:
            knots = None
        cs = curve(start, mid, goal, knots)
        margin = float(rng.choice([0.0, 0.1]))
        circle, dev, delta = _bulge_circle(cs, m, rng, margin)
        if dev < 0.05 or true_clearance(cs, circle) > margin - 0.5 * delta:
            continue
        sc = Scene(start, goal, [circle], bounds=((-30.0, 40.0), (-30.0, 30.0)))
        cost = PathCost(sc, n, m, margin=margin, knots_t=knots)
        t = cost.terms(mid.ravel()[None, :])
        tried += 1
        assert t.violation[0] > 0.0 or not np.isfinite(t.cost[0]), (
            f"trial {trial}: V = 0 although the curve enters the grown circle by "
            f"{margin - true_clearance(cs, circle):.4g} (bulge {dev:.3g})")
        caught += 1
    assert tried >= 200, tried


def test_the_map_certificate_sees_an_arc_bulging_into_a_cell_between_samples():
    # a near-circular arc (equal chords, near-constant curvature: the bound is nearly tight)
    # with one occupied cell just inside the margin, outside a chord's middle
    rng = np.random.default_rng(9)
    res = 0.02
    tried = 0
    for trial in range(60):
        radius, n = rng.uniform(2.0, 4.0), int(rng.integers(3, 7))
        a0, a1 = 0.0, rng.uniform(0.6, 1.6) * np.pi
        ang = np.linspace(a0, a1, n + 2)
        pts = radius * np.column_stack([np.cos(ang), np.sin(ang)])
        cs = curve(pts[0], pts[1:-1], pts[-1])
        m = n + 2  # one sample a knot: chords of equal length
        margin = float(rng.choice([0.05, 0.2]))
        k = int(rng.integers(0, m - 1))
        tk = (k + 0.5) / (m - 1)                         # the middle of chord k, in the parameter
        pk, pa, pb = cs(tk), cs(k / (m - 1)), cs((k + 1) / (m - 1))
        ab, ak = pb - pa, pk - pa
        dev = abs(ab[0] * ak[1] - ab[1] * ak[0]) / np.hypot(*ab)
        u = pk / np.hypot(*pk)                           # outwards, away from the arc's centre
        delta = 0.2 * dev
        c = pk + u * (margin - delta + 0.5 * res)
        span = radius + 1.0
        origin = (-span, -span)
        shape = int(np.ceil(2 * span / res))
        data = np.zeros((shape, shape), dtype=np.int8)
        i, j = int((c[1] - origin[1]) / res), int((c[0] - origin[0]) / res)
        data[i, j] = 100
        centre = np.array([origin[0] + (j + 0.5) * res, origin[1] + (i + 0.5) * res])
        t = np.linspace(0.0, 1.0, 4001)
        d = np.hypot(*np.maximum(np.abs(cs(t) - centre) - 0.5 * res, 0.0).T).min()
        if d >= margin - 0.1 * delta or dev < 0.01:
            continue
        sc = scene_from_grid(data, res, origin, start=tuple(pts[0]), goal=tuple(pts[-1]))
        tried += 1
        v = PathCost(sc, n, m, margin=margin).terms(pts[1:-1].ravel()[None, :])
        assert v.violation[0] > 0.0 or not np.isfinite(v.cost[0]), (trial, d, margin, dev)
    assert tried >= 30, tried


@pytest.mark.parametrize("uneven", [False, True])
def test_zero_violation_proves_the_exact_clearance_over_random_curves(uneven):
    rng = np.random.default_rng(11 + uneven)
    proved = 0
    for _ in range(600):
        n, m = int(rng.integers(1, 4)), int(rng.integers(4, 12))
        mid = np.column_stack([rng.uniform(1.0, 9.0, n), rng.uniform(-3.0, 3.0, n)])
        knots = np.r_[0.0, np.sort(rng.uniform(0.05, 0.95, n)), 1.0] if uneven else None
        cs = curve((0.0, 0.0), mid, (10.0, 0.0), knots)
        circles = [
            (float(rng.uniform(0, 10)), float(rng.uniform(-4, 4)), float(rng.uniform(0.1, 0.5)))
            for _ in range(3)
        ]
        margin = float(rng.choice([0.0, 0.15]))
        sc = Scene((0.0, 0.0), (10.0, 0.0), circles, bounds=((-30.0, 40.0), (-30.0, 30.0)))
        t = PathCost(sc, n, m, margin=margin, knots_t=knots).terms(mid.ravel()[None, :])
        if t.violation[0] == 0.0 and np.isfinite(t.cost[0]):
            proved += 1
            worst = min(true_clearance(cs, c) for c in circles)
            assert worst >= margin - 1e-9, (worst, margin)
    assert proved >= 50, proved


def test_spline_clearance_brackets_the_true_minimum_tightly():
    rng = np.random.default_rng(3)
    for _ in range(60):
        n = int(rng.integers(1, 5))
        mid = np.column_stack([rng.uniform(1.0, 9.0, n), rng.uniform(-3.0, 3.0, n)])
        knots = np.r_[0.0, np.sort(rng.uniform(0.05, 0.95, n)), 1.0]
        cs = curve((0.0, 0.0), mid, (10.0, 0.0), knots)
        circles = np.array([(rng.uniform(0, 10), rng.uniform(-4, 4), rng.uniform(0.1, 0.8))
                            for _ in range(int(rng.integers(1, 6)))])
        basis = spline_basis(n, 50, knots)
        pts = np.vstack([(0.0, 0.0), mid, (10.0, 0.0)])
        coef = piece_coefficients(basis, pts[:, 0] + 1j * pts[:, 1])
        true = min(true_clearance(cs, c) for c in circles)
        for tol in (1e-9, 0.05):  # a loose tolerance leaves the bounds apart: both must hold
            clr = spline_clearance(coef, basis.knots_t, circles, tol=tol, initial=4)
            assert clr.lower <= true + 1e-9, (tol, clr.lower, true)
            assert clr.upper >= true - 1e-9, (tol, clr.upper, true)
            assert clr.upper - clr.lower <= 2 * tol


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_polyline_clearance_is_exact_whichever_segment_is_nearest(k):
    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [9.0, 3.0], [9.0, 8.0]])
    a, b = path[k], path[k + 1]
    mid = 0.5 * (a + b)
    normal = np.array([-(b - a)[1], (b - a)[0]]) / np.hypot(*(b - a))
    side = -1.0 if k % 2 else 1.0
    circle = (*(mid + side * 0.9 * normal), 0.4)                    # 0.5 from segment k's middle
    clr, per_seg = polyline_clearance(path[:, 0] + 1j * path[:, 1], np.array([circle]))
    assert clr == pytest.approx(0.5, abs=1e-12)
    assert int(np.argmin(per_seg)) == k
    assert clr == pytest.approx(path_clearance(path, [circle]), abs=1e-12)
    sq = np.array([[*(mid + side * 1.0 * normal), 0.25]])          # a square 0.75 from it
    clr, per_seg = polyline_clearance(path[:, 0] + 1j * path[:, 1], np.zeros((0, 3)), squares=sq)
    assert clr == pytest.approx(0.75, abs=1e-12) and int(np.argmin(per_seg)) == k


def _reference_pso(fun, lb, ub, n, T, draws, w=1.0, damp=0.98, c1=1.5, c2=1.5, alpha=0.1):
    """
    Run the paper's PSO loop by loop (particle by particle, dimension by dimension).

    It is fed the random numbers the vectorised version drew, in the order it drew them.
    """
    d = len(lb)
    u = draws.pop(0)
    pos = [[lb[k] + u[i, k] * (ub[k] - lb[k]) for k in range(d)] for i in range(n)]
    vel = [[0.0] * d for _ in range(n)]
    f = [float(fun(np.array([p]))[0]) for p in pos]
    pbest, pbest_f = [p[:] for p in pos], f[:]
    g = min(range(n), key=lambda i: f[i])
    gbest, gbest_f = pos[g][:], f[g]
    history = []
    for _ in range(T):
        r1, r2 = draws.pop(0), draws.pop(0)
        for i in range(n):
            for k in range(d):
                vmax = alpha * (ub[k] - lb[k])
                v = (w * vel[i][k] + c1 * r1[i, k] * (pbest[i][k] - pos[i][k])
                     + c2 * r2[i, k] * (gbest[k] - pos[i][k]))
                v = min(max(v, -vmax), vmax)
                x = pos[i][k] + v
                if x < lb[k] or x > ub[k]:
                    v = -v
                vel[i][k], pos[i][k] = v, min(max(x, lb[k]), ub[k])
        for i in range(n):
            fi = float(fun(np.array([pos[i]]))[0])
            if fi < pbest_f[i]:
                pbest[i], pbest_f[i] = pos[i][:], fi
        j = min(range(n), key=lambda i: pbest_f[i])
        if pbest_f[j] < gbest_f:
            gbest, gbest_f = pbest[j][:], pbest_f[j]
        w *= damp
        history.append(gbest_f)
    return gbest_f, np.array(gbest), np.array(history)


def test_pso_equals_the_reference_loop_on_the_same_draws():
    lb, ub = np.array([-4.0, -1.0, 0.0]), np.array([5.0, 3.0, 2.0])

    def fun(X):
        return np.sum((X - [1.0, 2.5, 0.3]) ** 2, axis=1) + np.sin(3 * X[:, 0])
    rng = RecordingGenerator(5)
    res = minimize_pso(fun, lb, ub, num_agents=9, max_iterations=40, seed=rng)
    fit, pos, hist = _reference_pso(fun, lb, ub, 9, 40, list(rng.log))
    np.testing.assert_allclose(res.history, hist, rtol=1e-12, atol=1e-12)
    assert res.fun == pytest.approx(fit, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(res.x, pos, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", scenes.names())
@pytest.mark.parametrize("margin", [0.0, 0.1])
def test_the_route_seed_is_certified_and_near_the_optimum(name, margin):
    sc = scenes.get(name)
    route = find_route(sc, margin)
    assert path_clearance(route.path, [o.as_tuple() for o in sc.obstacles]) >= margin - 1e-9
    n = middle_points_for(route)
    cost = PathCost(sc, n, max(100, 16 * (n + 1) + 1), margin=margin)
    guess = route_guess(cost, seed_points(sc, route, n, margin), np.random.default_rng(0))
    t = cost.terms(guess[None, :])
    exact = shortest_path(sc, margin=margin).length
    assert t.violation[0] == 0.0 and np.isfinite(t.cost[0])
    assert t.length[0] <= 1.01 * exact, t.length[0] / exact


def test_feasible_means_the_published_path_keeps_the_margin_the_issues_case():
    sc = Scene((0.0, 0.0), (8.0, 6.0), [(3, 2, 1), (5, 5, 0.8), (2, 4, 0.7), (6, 2, 0.3)],
               bounds=((-10.0, 10.0), (-10.0, 10.0)))
    mid = [[3.3632, -0.6356], [0.8507, 2.4338], [-0.1229, 3.4324], [2.6335, -0.8033]]
    r = evaluate(sc, mid, num_interpolation_points=6, margin=0.05, objective="paper")
    circles = [o.as_tuple() for o in sc.obstacles]
    if r.feasible:
        assert path_clearance(r.path, circles) >= 0.05 - 1e-9
    assert r.path_clearance == pytest.approx(path_clearance(r.path, circles), abs=1e-9)


@pytest.mark.parametrize("objective", ["certified", "paper"])
def test_feasible_means_the_published_path_keeps_the_margin_over_random_plans(objective):
    rng = np.random.default_rng(21)
    feasible = 0
    for k in range(100):
        circles = []
        while len(circles) < 5:
            c = (float(rng.uniform(1, 9)), float(rng.uniform(-3, 3)), float(rng.uniform(0.3, 1.2)))
            if math.hypot(c[0], c[1]) > c[2] + 0.3 and math.hypot(c[0] - 10, c[1]) > c[2] + 0.3:
                circles.append(c)
        sc = Scene((0.0, 0.0), (10.0, 0.0), circles, bounds=((-5.0, 15.0), (-8.0, 8.0)))
        margin = float(rng.choice([0.0, 0.1]))
        n, m = int(rng.integers(2, 5)), int(rng.integers(6, 30))
        r = plan(sc, seed=k, max_iterations=30, num_agents=10, num_middle_points=n,
                 num_interpolation_points=m, margin=margin, objective=objective, refine=0)
        if r.feasible:
            feasible += 1
            assert path_clearance(r.path, circles) >= margin - 1e-9, (k, r.path_clearance)
            assert r.path[0] == pytest.approx(sc.start) and r.path[-1] == pytest.approx(sc.goal)
    assert feasible >= 10, feasible


def test_start_that_sees_the_goal_gets_the_segment_without_the_whole_budget():
    """The segment is the exact optimum: the runs stop once stalled (#20), paper preset aside."""
    scene = Scene(start=(0.0, 0.0), goal=(4.0, 6.0), bounds=((-1, 10), (-1, 10)),
                  obstacles=[(8.0, 1.0, 0.5)])
    for margin in (0.0, 0.3):
        res = plan(scene, margin=margin, seed=0)
        assert res.success and res.length == pytest.approx(np.hypot(4.0, 6.0), abs=1e-9)
        budget = 2 * res.settings["num_agents"] * res.settings["max_iterations"]
        assert res.evaluations < budget / 5, res.evaluations
    # a budget the caller sets is run whole
    res = plan(scene, seed=0, max_iterations=100)
    assert res.evaluations >= 2 * res.settings["num_agents"] * 100
