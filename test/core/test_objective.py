"""The cost of Eqs 7-13 on hand-computed cases; the certified variant; the grid index."""

import numpy as np
import pytest

from mpa_planner.core import PathCost, Scene, evaluate, plan, scenes

LINE = [
    (0.8, 0.0),
    (1.6, 0.0),
    (2.4, 0.0),
    (3.2, 0.0),
]  # equally spaced on y = 0: the spline is the line


def test_paper_cost_hand_computed_single_obstacle():
    sc = Scene((0, 0), (4, 0), [(2.0, 0.95, 1.0)])  # middle points (1.6, 0), (2.4, 0) outside
    ev = evaluate(sc, LINE, num_interpolation_points=100, penalty=100.0, objective="paper")
    x = np.linspace(0, 4, 100)  # samples of the straight line
    d = np.hypot(x - 2.0, 0.95)
    assert np.sum(d < 1.0) > 0
    V = np.sum(np.maximum(1 - d / 1.0, 0))
    assert ev.length == pytest.approx(4.0, abs=1e-12)
    assert ev.violation == pytest.approx(V, rel=1e-12)
    assert ev.cost == pytest.approx(4.0 * (1 + 100.0 * V), rel=1e-12)


def test_paper_cost_sums_over_obstacles_and_scales_with_rho():
    obs = [(1.2, 0.45, 0.5), (2.8, -0.5, 0.6)]  # middle points stay outside
    sc = Scene((0, 0), (4, 0), obs)
    x = np.linspace(0, 4, 50)
    V = sum(np.sum(np.maximum(1 - np.hypot(x - ox, oy) / r, 0)) for ox, oy, r in obs)
    for rho in (0.0, 1.0, 37.5):
        ev = evaluate(sc, LINE, num_interpolation_points=50, penalty=rho, objective="paper")
        assert ev.violation == pytest.approx(V, rel=1e-12)
        assert ev.cost == pytest.approx(4.0 * (1 + rho * V), rel=1e-12)


def test_margin_inflates_radii():
    sc = Scene((0, 0), (4, 0), [(2.0, 1.2, 1.0)])  # clear by 0.2
    assert evaluate(sc, LINE, objective="paper").violation == 0.0
    ev = evaluate(sc, LINE, objective="paper", margin=0.3)  # r_eff = 1.3 > 1.2
    x = np.linspace(0, 4, 100)
    V = np.sum(np.maximum(1 - np.hypot(x - 2.0, 1.2) / 1.3, 0))
    assert ev.violation == pytest.approx(V, rel=1e-12)
    assert ev.min_clearance == pytest.approx(0.2, abs=1e-9) and not ev.feasible
    assert evaluate(sc, LINE, margin=0.1).feasible


def test_middle_point_inside_obstacle_is_infinite():
    sc = Scene((0, 0), (4, 0), [(1.6, 0.1, 0.3)])  # contains the second middle point
    for objective in ("paper", "certified"):
        ev = evaluate(sc, LINE, objective=objective)
        assert ev.cost == np.inf and not ev.feasible


def test_certified_catches_what_samples_miss():
    # Obstacle just touching the line between two samples: samples at x = 4 i / 9.
    # Centre at x between samples 4 and 5, radius so the line enters by 1e-4 but no sample does.
    xs = np.linspace(0, 4, 10)
    cx = 0.5 * (xs[4] + xs[5])
    half = 0.5 * (xs[5] - xs[4])
    r = 0.5
    cy = r - 1e-4  # line dips 1e-4 into the circle
    assert np.hypot(half, cy) > r  # both neighbouring samples are outside
    sc = Scene((0, 0), (4, 0), [(cx, cy, r)])
    paper = evaluate(sc, LINE, num_interpolation_points=10, objective="paper")
    cert = evaluate(sc, LINE, num_interpolation_points=10, objective="certified")
    assert paper.violation == 0.0 and paper.cost == pytest.approx(4.0)
    assert cert.violation > 0.0 and cert.cost > 4.0
    assert paper.min_clearance == pytest.approx(-1e-4, abs=1e-9) and not paper.feasible


def test_certified_zero_violation_proves_clearance():
    rng = np.random.default_rng(5)
    sc = Scene((0, 0), (8, 6), [(3, 2, 1.0), (5, 5, 0.8), (2, 4, 0.7)])
    cost = PathCost(sc, 4, 60, objective="certified", margin=0.05)
    X = rng.uniform(-1, 9, (4000, 8))
    t = cost.terms(X)
    ok = np.nonzero((t.violation == 0) & np.isfinite(t.cost))[0]
    assert len(ok) > 20
    for i in ok[:40]:
        ev = evaluate(sc, X[i].reshape(4, 2), num_interpolation_points=60, margin=0.05)
        assert ev.min_clearance >= 0.05 and ev.feasible
        assert ev.path_clearance >= 0.05


def test_certified_violation_hand_computed_on_a_straight_line():
    # Equally spaced knots on y = 0: the spline is the line, c'' = 0, so the deviation bound is 0
    # and every sample's half chord is l = 2 / (M - 1). Term per sample:
    # ((r + slack)^2 + l^2 - d^2) / (r + slack)^2, kept where positive (module docstring).
    M, r, slack = 40, 0.5, 1e-9
    sc = Scene((0, 0), (4, 0), [(2.0, 0.45, r)])
    ev = evaluate(sc, LINE, num_interpolation_points=M, objective="certified")
    x = np.linspace(0, 4, M)
    half = 2.0 / (M - 1)
    R = r + slack
    v = (R * R + half * half - ((x - 2.0) ** 2 + 0.45**2)) / (R * R)
    assert np.sum(v > 0) > 0
    assert ev.violation == pytest.approx(np.sum(np.maximum(v, 0)), rel=1e-9)
    assert ev.cost == pytest.approx(4.0 * (1 + 100.0 * ev.violation), rel=1e-12)


def test_certified_counts_the_curve_leaving_the_bounds():
    # knots inside the box, curve overshooting it: the paper's objective does not see it,
    # the certified one charges the excursion of the pieces' inner Bezier control points
    sc = Scene((0, 0), (4, 0), [], bounds=((-1, 5), (-1.05, 1.05)))
    mid = [(1.0, 1.0), (2.0, -1.0), (3.0, 1.0), (3.5, -1.0)]
    cert = evaluate(sc, mid, objective="certified")
    paper = evaluate(sc, mid, objective="paper")
    assert paper.violation == 0.0 and not cert.inside_bounds and not cert.feasible
    assert cert.violation > 0.0
    inside = evaluate(
        sc, [(0.8, 0.1), (1.6, -0.1), (2.4, 0.1), (3.2, -0.1)], objective="certified"
    )
    assert inside.violation == 0.0 and inside.inside_bounds and inside.feasible


def test_certified_zero_violation_proves_the_curve_is_in_the_bounds():
    rng = np.random.default_rng(8)
    sc = Scene((0, 0), (3, 3), [], bounds=((-1, 4), (-1, 4)))
    cost = PathCost(sc, 4, 100, objective="certified")
    X = rng.uniform(-1, 4, (3000, 8))
    t = cost.terms(X)
    ok = np.nonzero(t.violation == 0)[0]
    bad = np.nonzero(t.violation > 0)[0]
    assert len(ok) > 20 and len(bad) > 20
    for i in ok[:30]:
        assert evaluate(sc, X[i].reshape(4, 2)).inside_bounds


def test_no_obstacles_gives_straight_line():
    sc = Scene((-3, 1), (6, -4), [])
    res = plan(sc, seed=0)
    assert res.length == pytest.approx(np.hypot(9, 5), abs=1e-3)
    assert res.feasible and res.min_clearance == np.inf


@pytest.mark.parametrize("objective", ["paper", "certified"])
@pytest.mark.parametrize("radii", [(0.05, 0.4), (0.01, 2.0)])
def test_grid_index_gives_same_costs_as_dense(objective, radii):
    rng = np.random.default_rng(11)
    obs = np.column_stack([rng.uniform(-9, 9, (300, 2)), rng.uniform(*radii, 300)])
    keep = (np.hypot(obs[:, 0], obs[:, 1]) > obs[:, 2] + 0.1) & (
        np.hypot(obs[:, 0] - 7, obs[:, 1] - 7) > obs[:, 2] + 0.1
    )
    sc = Scene((0, 0), (7, 7), [tuple(o) for o in obs[keep]])
    dense = PathCost(sc, 4, 100, objective=objective, grid_threshold=10**9)
    grid = PathCost(sc, 4, 100, objective=objective, grid_threshold=0)
    assert grid.circle_backend == "pairs" and dense.circle_backend == "dense"
    X = np.vstack(
        [
            rng.uniform(-10, 10, (200, 8)),  # wild paths
            np.tile(np.linspace(0, 7, 6)[1:-1].repeat(2), (200, 1)) + rng.normal(0, 0.3, (200, 8)),
        ]
    )
    a, b = dense.terms(X), grid.terms(X)
    np.testing.assert_array_equal(a.inside, b.inside)
    np.testing.assert_allclose(a.violation, b.violation, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.cost, b.cost, rtol=1e-9)


def test_the_best_certified_agent_is_the_cheapest_with_no_violation():
    from mpa_planner.core.objective import BestCertified, CostTerms

    best = BestCertified()
    X = np.arange(8.0).reshape(4, 2)

    def offer(cost, violation):
        c, v = np.array(cost, float), np.array(violation, float)
        best.offer(X, CostTerms(c, v, np.zeros(4, bool), c))

    offer([3.0, 1.0, 2.0, np.inf], [0.0, 0.5, 0.0, 0.0])  # the cheapest agent violates
    assert best.cost == 2.0 and np.array_equal(best.x, X[2])
    offer([2.5, 2.5, 2.5, 2.5], [0.0] * 4)  # not cheaper: kept
    assert best.cost == 2.0 and np.array_equal(best.x, X[2])
    offer([9.0, 1.5, 9.0, 9.0], [0.0] * 4)
    assert best.cost == 1.5 and np.array_equal(best.x, X[1])
    X[1] = -1.0  # a copy was kept, not the caller's array
    assert np.array_equal(best.x, [2.0, 3.0])


def test_a_plan_answers_with_the_best_certified_agent_when_the_optimiser_ends_inside(
        monkeypatch):
    import mpa_planner.core.planner as planner

    real = planner.optimise

    def ending_inside(cost, *args, **kw):  # the optimiser's answer: straight through obstacles
        run = real(cost, *args, **kw)
        n = cost.dim // 2
        t = np.arange(1, n + 1) / (n + 1)
        run.x = np.column_stack([4.0 * t, 6.0 * t]).ravel()
        return run

    monkeypatch.setattr(planner, "optimise", ending_inside)
    sc = scenes.get("1a")
    res = plan(sc, seed=0, max_iterations=40)
    assert res.feasible and res.violation == 0.0  # an agent certified on the way answers
    paper = plan(sc, preset="paper", seed=0, max_iterations=40)  # no safeguards: as it ended
    assert not paper.feasible
