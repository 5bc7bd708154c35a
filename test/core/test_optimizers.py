"""MPA and PSO: budgets, reproducibility, convergence on functions with known optima."""

import math

import numpy as np
import pytest

from mpa_planner.core import minimize_mpa, minimize_pso, plan, scenes
from mpa_planner.core.optimizers import levy_steps
from recording import RecordingGenerator  # test/core's helper


def sphere(X):
    return np.sum((X - 1.5) ** 2, axis=1)


def test_mantegna_sigma_and_levy_tail():
    # sigma_u for beta = 1.5 is 0.696574... (Mantegna 1994)
    num = math.gamma(2.5) * math.sin(math.pi * 0.75)
    den = math.gamma(1.25) * 1.5 * 2**0.25
    assert (num / den) ** (1 / 1.5) == pytest.approx(0.6965745, abs=1e-6)
    z = levy_steps(np.random.default_rng(0), 200000, 1.5)
    # heavy tail: P(|z| > 10) ~ C * 10^-1.5, far above a normal's
    assert 0.01 < np.mean(np.abs(z) > 10) < 0.1
    assert np.median(np.abs(z)) == pytest.approx(0.6, abs=0.15)


@pytest.mark.parametrize("variant", ["original", "simplified"])
def test_mpa_budget_and_convergence(variant):
    res = minimize_mpa(
        sphere,
        -10 * np.ones(6),
        10 * np.ones(6),
        num_agents=20,
        max_iterations=300,
        seed=1,
        variant=variant,
    )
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
    res = minimize_mpa(
        sphere,
        -10 * np.ones(4),
        10 * np.ones(4),
        num_agents=10,
        max_iterations=100,
        seed=2,
        num_populations=3,
    )
    assert res.nfev == 2 * 30 * 100
    assert res.population_best.shape == (3, 4) and res.fun < 1e-4


def test_mpa_stays_in_bounds_and_callback_stops():
    seen = []

    def cb(it, f, x):
        seen.append(x)
        return it == 9

    res = minimize_mpa(
        lambda X: -X.sum(1),
        np.zeros(3),
        np.ones(3),
        num_agents=8,
        max_iterations=100,
        seed=0,
        callback=cb,
    )
    assert res.nit == 10 and res.status == 1 and len(seen) == 10
    assert np.all((res.x >= 0) & (res.x <= 1))  # the best point found lies in the bounds
    np.testing.assert_allclose(res.x, 1.0)  # maximum at the upper bound, reached by clipping


def test_pso_budget_and_convergence():
    res = minimize_pso(
        sphere, -10 * np.ones(6), 10 * np.ones(6), num_agents=30, max_iterations=300, seed=4
    )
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


# --- faithfulness to the reference MPA ------------------------------------------------------


def test_move_coefficients_match_the_reference_steps():
    from mpa_planner.core.optimizers.mpa import move_coefficients

    rng = np.random.default_rng(3)
    n, d, half, p, cf = 7, 3, 3, 0.5, 0.37
    prey, elite = rng.normal(size=(n, d)), rng.normal(size=(1, d))
    r, rb, rl = rng.random((n, d)), rng.normal(size=(n, d)), rng.normal(size=(n, d))
    ref = {
        1: prey + p * r * (rb * (elite - rb * prey)),
        3: elite + p * cf * (rl * (rl * elite - prey)),
        2: np.vstack(
            [
                (prey + p * r * (rl * (elite - rl * prey)))[:half],
                (elite + p * cf * (rb * (rb * elite - prey)))[half:],
            ]
        ),
    }
    args = {1: (r, rb, None), 2: (r[:half], rb[half:], rl[:half]), 3: (None, None, rl)}
    for phase in (1, 2, 3):
        a, b = move_coefficients(phase, p, cf, *args[phase], half)
        np.testing.assert_allclose(a * elite + b * prey, ref[phase], rtol=1e-12, atol=1e-12)


def _reference_mpa(fun, lb, ub, n, T, draws):
    """
    Run the authors' MPA.m transcribed loop by loop (agent by agent, dimension by dimension).

    It is fed the random numbers the vectorised version drew, in the order it drew them.
    """
    d, P, FADs, half = len(lb), 0.5, 0.2, n // 2
    sigma = 0.05 * (
        math.gamma(2.5) * math.sin(math.pi * 0.75) / (math.gamma(1.25) * 1.5 * 2**0.25)
    ) ** (1 / 1.5)
    prey = draws.pop(0)[:, :] * (ub - lb) + lb  # initial_population("uniform")
    top_fit, top_pos = np.inf, prey[0].copy()
    fit_old = prey_old = None
    history = []

    def evaluate():
        nonlocal top_fit, top_pos
        fit = np.empty(n)
        for i in range(n):
            prey[i] = np.minimum(np.maximum(prey[i], lb), ub)
            fit[i] = fun(prey[i][None, :])[0]
            if fit[i] < top_fit:
                top_fit, top_pos = fit[i], prey[i].copy()
        return fit

    def memory(fit):
        nonlocal fit_old, prey_old
        for i in range(n):
            if fit_old[i] < fit[i]:
                prey[i], fit[i] = prey_old[i], fit_old[i]
        fit_old, prey_old = fit.copy(), prey.copy()

    blocks = []  # (first iteration, phase) of each run
    for it in range(T):
        ph = 1 if it < T / 3 else (2 if T / 3 < it < 2 * T / 3 else 3)
        if not blocks or blocks[-1][1] != ph:
            blocks.append((it, ph))
    blocks.append((T, 0))
    for (i0, ph), (i1, _) in zip(blocks[:-1], blocks[1:]):
        R = RB = RL = None
        if ph == 1:
            R, RB = draws.pop(0)[:, 0], draws.pop(0)[:, 0]
        elif ph == 2:
            R, RB, nrm = draws.pop(0)[:, 0], draws.pop(0)[:, 0], draws.pop(0)[:, :, 0]
            RL = sigma * nrm[0] / np.abs(nrm[1]) ** (1 / 1.5)
        else:
            nrm = draws.pop(0)[:, :, 0]
            RL = sigma * nrm[0] / np.abs(nrm[1]) ** (1 / 1.5)
        extra = draws.pop(0)[:, 0]  # (L, 2 + 2n)
        jumps = extra[:, 0] < FADs
        u = draws.pop(0)  # (2, jumps, n, d)
        jump_no = 0
        for it in range(i0, i1):
            j = it - i0
            fit = evaluate()
            if it == 0:
                fit_old, prey_old = fit.copy(), prey.copy()
            memory(fit)
            elite = top_pos.copy()
            CF = (1 - it / T) ** (2 * it / T)
            for i in range(n):
                for k in range(d):
                    if ph == 1:
                        step = RB[j, i, k] * (elite[k] - RB[j, i, k] * prey[i, k])
                        prey[i, k] = prey[i, k] + P * R[j, i, k] * step
                    elif ph == 2 and i >= half:  # MATLAB's i > n/2 (1-based)
                        rb = RB[j, i - half, k]
                        step = rb * (rb * elite[k] - prey[i, k])
                        prey[i, k] = elite[k] + P * CF * step
                    elif ph == 2:
                        step = RL[j, i, k] * (elite[k] - RL[j, i, k] * prey[i, k])
                        prey[i, k] = prey[i, k] + P * R[j, i, k] * step
                    else:
                        step = RL[j, i, k] * (RL[j, i, k] * elite[k] - prey[i, k])
                        prey[i, k] = elite[k] + P * CF * step
            fit = evaluate()
            memory(fit)
            if jumps[j]:  # FADs effect
                U = u[0, jump_no] < FADs
                prey[:] = prey + CF * ((lb + u[1, jump_no] * (ub - lb)) * U)
                jump_no += 1
            else:  # eddy formation
                r = extra[j, 1]
                p1, p2 = np.argsort(extra[j, 2:2 + n]), np.argsort(extra[j, 2 + n:])
                prey[:] = prey + (FADs * (1 - r) + r) * (prey[p1] - prey[p2])
            history.append(top_fit)
    return top_fit, top_pos, np.array(history)


@pytest.mark.parametrize("n", [6, 70])  # eddies by one product / by indexing
def test_mpa_equals_the_reference_loop_on_the_same_draws(n):
    lb, ub = np.array([-4.0, -1.0, 0.0]), np.array([5.0, 3.0, 2.0])
    fun = lambda X: np.sum((X - [1.0, 2.5, 0.3]) ** 2, axis=1) + np.sin(3 * X[:, 0])  # noqa: E731
    T = 12  # T/3 and 2T/3 whole: phase 3 there
    rng = RecordingGenerator(11)
    res = minimize_mpa(fun, lb, ub, num_agents=n, max_iterations=T, seed=rng)
    fit, pos, hist = _reference_mpa(fun, lb, ub, n, T, list(rng.log))
    np.testing.assert_allclose(res.history, hist, rtol=1e-12, atol=1e-12)
    assert res.fun == pytest.approx(fit, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(res.x, pos, rtol=1e-12, atol=1e-12)


def test_a_stalled_run_ends_early_as_converged_and_an_unstalled_one_runs_its_budget():
    from mpa_planner.core.optimizers import minimize_mpa
    from mpa_planner.core.refine import refine_population

    def flat(X):  # a plateau: nothing to gain after the first iteration
        return np.ones(len(X))

    lo, hi = np.zeros(4), np.ones(4)
    res = minimize_mpa(flat, lo, hi, num_agents=6, max_iterations=200, seed=0,
                       stall_iterations=10)
    assert res.status == 0 and res.nit == 11 and "converged" in res.message
    full = minimize_mpa(flat, lo, hi, num_agents=6, max_iterations=200, seed=0)
    assert full.nit == 200
    # a function that keeps improving is not stopped
    sphere = minimize_mpa(lambda X: np.sum((X - 0.3) ** 2, axis=1) + 1.0, lo, hi, num_agents=6,
                          max_iterations=60, seed=0, stall_iterations=50, stall_tol=0.0)
    assert sphere.nit >= 51
    flat.lower, flat.upper = lo, hi
    ref = refine_population(flat, np.full((1, 4), 0.5), np.random.default_rng(0), iterations=100,
                            stall_iterations=5)
    assert ref.nit == 6
    with pytest.raises(ValueError, match="stall_iterations"):
        minimize_mpa(flat, lo, hi, num_agents=6, max_iterations=20, seed=0, stall_iterations=0)


def test_the_registry_names_options_that_its_optimisers_take():
    # the planner checks a plan's options against the registry: each must be a real argument
    import inspect

    from mpa_planner.core import ALGORITHMS
    from mpa_planner.core.optimizers import OPTIMIZERS

    assert ALGORITHMS == tuple(OPTIMIZERS)
    for name, opt in OPTIMIZERS.items():
        params = inspect.signature(opt.minimize).parameters
        assert opt.options <= set(params), (name, opt.options - set(params))
        assert ("num_populations" in params) == opt.populations, name
        assert ("stall_iterations" in params and "stall_tol" in params) == opt.stalls, name


class _Shifted:
    """``S`` separate spheres, centre ``c_s``: rows ``s k .. s k + k - 1`` are sphere ``s``'s."""

    def __init__(self, centres, lower, upper):
        self.centres = np.asarray(centres, float)
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.rows = np.zeros(len(self.centres), int)  # rows evaluated per problem

    def __call__(self, X, which=None):
        which = np.arange(len(self.centres)) if which is None else np.asarray(which)
        k = len(X) // len(which)
        c = np.repeat(self.centres[which], k, axis=0)
        np.add.at(self.rows, which, k)
        return np.sum((X - c) ** 2, axis=1)


def test_mpa_independent_populations_solve_their_own_problems():
    centres = [[1.5, -2.0, 3.0], [-4.0, 0.5, 2.0], [7.0, 7.0, -7.0]]
    fun = _Shifted(centres, -10 * np.ones(3), 10 * np.ones(3))
    res = minimize_mpa(fun, fun.lower, fun.upper, num_agents=10, max_iterations=150, seed=4,
                       num_populations=3, independent=True)
    assert res.x.shape == (3, 3) and res.fun.shape == (3,)
    np.testing.assert_allclose(res.x, centres, atol=1e-2)
    assert res.history[-1] == pytest.approx(res.fun.sum())
    # a stall (every population's) ends the run as converged
    easy = minimize_mpa(_Shifted(centres[:2], fun.lower, fun.upper), fun.lower, fun.upper,
                        num_agents=10, max_iterations=150, seed=4, num_populations=2,
                        independent=True, stall_iterations=5, stall_tol=1e-3)
    assert easy.nit < 150 and "converged" in easy.message


def test_refine_of_independent_starts_stops_each_once_stalled():
    from mpa_planner.core.refine import refine_population

    centres = np.array([[1.0, 2.0, 3.0, 4.0], [-3.0, 0.0, 1.0, 2.0]])
    fun = _Shifted(centres, -10 * np.ones(4), 10 * np.ones(4))
    starts = centres + np.array([[0.0] * 4, [2.0, -1.0, 1.0, 0.5]])  # the first at its optimum
    res = refine_population(fun, starts, np.random.default_rng(0), iterations=200, lam=8,
                            sigma0=0.05, stall_iterations=5, stall_tol=1e-6, independent=True)
    assert res.x.shape == (2, 4) and res.fun.shape == (2,)
    np.testing.assert_array_equal(res.x[0], starts[0])  # never worse than its start
    assert res.fun[1] < 1e-4 * fun(starts[1:2], [1])[0]
    # the first start stalled after 5 iterations and was not evaluated again
    assert fun.rows[0] == 1 + 8 * 6
    assert fun.rows[1] > fun.rows[0] and res.nfev == fun.rows.sum() - 1
    assert res.history[-1] == pytest.approx(res.fun.sum())


class _Valley(_Shifted):
    """A quadratic per problem (axes scaled 1..10), with its gradient."""

    def __init__(self, centres, lower, upper, with_gradient):
        super().__init__(centres, lower, upper)
        self.scale = np.logspace(0, 1, self.centres.shape[1])
        if with_gradient:
            self.gradient = lambda X, which: 2 * self.scale * (X - self.centres[which])

    def __call__(self, X, which=None):
        which = np.arange(len(self.centres)) if which is None else np.asarray(which)
        k = len(X) // len(which)
        c = np.repeat(self.centres[which], k, axis=0)
        return np.sum(self.scale * (X - c) ** 2, axis=1)


def test_refine_steps_down_the_gradient_where_the_cost_has_one():
    # the same starts and draws, with and without the cost's gradient: the line's candidates
    # reach the valley's floor far sooner than Gaussian steps alone, and stay in the bounds
    from mpa_planner.core.refine import refine_population

    centres = np.array([[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [-3.0, 0.0, 1.0, 2.0, 9.9, -9.9]])
    lo, hi = -10 * np.ones(6), 10 * np.ones(6)
    starts = np.zeros((2, 6))
    got = {}
    for with_gradient in (False, True):
        fun = _Valley(centres, lo, hi, with_gradient)
        got[with_gradient] = refine_population(fun, starts, np.random.default_rng(3),
                                               iterations=40, lam=8, sigma0=0.02,
                                               independent=True)
    assert np.all(got[True].fun < 1e-3 * got[False].fun)
    assert np.all(got[True].x >= lo) and np.all(got[True].x <= hi)
    assert got[True].history[-1] == pytest.approx(got[True].fun.sum())
