"""MPA and PSO: budgets, reproducibility, convergence on functions with known optima."""
import math

import numpy as np
import pytest

from mpa_planner.core import minimize_mpa, minimize_pso, plan, scenes
from mpa_planner.core.optimizers import levy_steps


def sphere(X):
    return np.sum((X - 1.5) ** 2, axis=1)


def test_mantegna_sigma_and_levy_tail():
    # sigma_u for beta = 1.5 is 0.696574... (Mantegna 1994)
    num = math.gamma(2.5) * math.sin(math.pi * 0.75)
    den = math.gamma(1.25) * 1.5 * 2 ** 0.25
    assert (num / den) ** (1 / 1.5) == pytest.approx(0.6965745, abs=1e-6)
    z = levy_steps(np.random.default_rng(0), 200000, 1.5)
    # heavy tail: P(|z| > 10) ~ C * 10^-1.5, far above a normal's
    assert 0.01 < np.mean(np.abs(z) > 10) < 0.1
    assert np.median(np.abs(z)) == pytest.approx(0.6, abs=0.15)


@pytest.mark.parametrize("variant", ["original", "simplified"])
def test_mpa_budget_and_convergence(variant):
    res = minimize_mpa(sphere, -10 * np.ones(6), 10 * np.ones(6), num_agents=20, max_iterations=300,
                       seed=1, variant=variant)
    assert res.nfev == 2 * 20 * 300 and res.nit == 300
    assert np.all(np.diff(res.history) <= 0)
    if variant == "original":
        assert res.fun < 1e-6
        np.testing.assert_allclose(res.x, 1.5, atol=1e-3)
    else:
        # without memory and FADs the moves are biased toward the origin (elite - R * prey) and
        # a coordinate can settle near 0 (sphere value 2.25): still a large improvement
        assert res.fun < 0.1 * res.history[0]


def test_mpa_several_populations():
    res = minimize_mpa(sphere, -10 * np.ones(4), 10 * np.ones(4), num_agents=10, max_iterations=100,
                       seed=2, num_populations=3)
    assert res.nfev == 2 * 30 * 100
    assert res.population_best.shape == (3, 4) and res.fun < 1e-4


def test_mpa_stays_in_bounds_and_callback_stops():
    seen = []

    def cb(it, f, x):
        seen.append(x)
        return it == 9

    res = minimize_mpa(lambda X: -X.sum(1), np.zeros(3), np.ones(3), num_agents=8, max_iterations=100,
                       seed=0, callback=cb)
    assert res.nit == 10 and res.status == 1 and len(seen) == 10
    assert np.all((res.x >= 0) & (res.x <= 1))           # the best point found lies in the bounds
    np.testing.assert_allclose(res.x, 1.0)               # maximum at the upper bound, reached by clipping


def test_pso_budget_and_convergence():
    res = minimize_pso(sphere, -10 * np.ones(6), 10 * np.ones(6), num_agents=30, max_iterations=300, seed=4)
    assert res.nfev == 30 * 301
    assert res.fun < 1e-3


@pytest.mark.parametrize("algorithm", ["mpa", "pso"])
def test_same_seed_same_result_bit_for_bit(algorithm):
    sc = scenes.get("1c")
    a = plan(sc, algorithm=algorithm, seed=42, max_iterations=60)
    b = plan(sc, algorithm=algorithm, seed=42, max_iterations=60)
    assert a.seed == b.seed == 42
    np.testing.assert_array_equal(a.middle_points, b.middle_points)
    np.testing.assert_array_equal(a.history, b.history)
    assert a.cost == b.cost
    c = plan(sc, algorithm=algorithm, seed=43, max_iterations=60)
    assert not np.array_equal(a.middle_points, c.middle_points)


def test_seed_none_is_recorded_and_replayable():
    sc = scenes.get("1a")
    a = plan(sc, seed=None, max_iterations=40)
    assert isinstance(a.seed, int)
    b = plan(sc, seed=a.seed, max_iterations=40)
    np.testing.assert_array_equal(a.middle_points, b.middle_points)


def test_pso_plans_feasible_path_on_1a():
    res = plan(scenes.get("1a"), algorithm="pso", preset="paper", seed=0)
    assert res.algorithm == "pso" and res.evaluations == 25 * 501
    assert res.feasible


def test_plan_callback_preempts():
    calls = []
    res = plan(scenes.get("1a"), seed=0, callback=lambda it, f, x: calls.append(it) or it >= 4)
    assert res.status == "stopped" and not res.success
    assert calls == [0, 1, 2, 3, 4]
