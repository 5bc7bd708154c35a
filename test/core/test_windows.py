"""Long routes in windows: bounded sub-problems, one C2 spline, certified; time limits kept."""

import time

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from mpa_planner.core import PlanObserver, PlanStatus, Scene, map_from_grid, plan, scenes
from mpa_planner.core import synthetic_maps as synthetic
from mpa_planner.core.geometry import spline_clearance
from mpa_planner.core.objective import PathCost
from mpa_planner.core.window_stack import WindowStack
from mpa_planner.core.windows import WINDOW_CORE, Pinned, Sweep, window_stacks, windows_for
from occupied_cells import cell_clearance  # test/core's helper


def _maze_pair():
    """Return a maze route of many turns (a windowed plan), its map and margin."""
    data, res = synthetic.maze(0, rows=12, cols=12, corridor=2)
    grid = map_from_grid(data, res)
    s, g = grid.cell_centres([1, data.shape[0] - 2], [1, data.shape[1] - 2])
    return Scene(tuple(s), tuple(g), (), grid.bounds, grid=grid), grid, 0.25 * res


def test_windows_cover_every_middle_point_once_with_bounded_size():
    for n in (25, 37, 160, 1001):
        wins = windows_for(n)
        moved = np.concatenate([np.arange(w.a, w.b) for w in wins])
        np.testing.assert_array_equal(moved, np.arange(1, n + 1))  # knots 1..N, once each
        assert max(w.b - w.a for w in wins) <= WINDOW_CORE
        for w in wins:
            assert 0 <= w.lo < w.a < w.b <= w.hi + 1 <= n + 2
            assert w.lo == 0 or w.a - w.lo == 4
            assert w.hi == n + 1 or w.hi - (w.b - 1) == 4


def test_a_window_sub_spline_is_the_whole_spline_where_its_points_are():
    # the clamped sub-problem reproduces the whole not-a-knot spline exactly (closed form: a
    # cubic spline is fixed by its knots and the end derivatives)
    rng = np.random.default_rng(3)
    n = 40
    x = rng.uniform(-8, 8, 2 * n)
    sc = Scene((-9, -9), (9, 9), (), ((-10, 10), (-10, 10)))
    t = np.r_[0.0, np.sort(rng.uniform(0, 1, n)), 1.0]
    sweep = Sweep(sc, x, t, 801)
    whole = CubicSpline(t, sweep.knots, bc_type="not-a-knot")
    for w in windows_for(n):
        sub, sub_t, m, tangents, xw, fixed = sweep.problem(w, 4)
        cost = PathCost(sub, len(xw) // 2, m, knots_t=sub_t, end_tangents=tangents)
        got = cost.samples(xw[None, :])[0]
        want = whole(t[w.lo] + (t[w.hi] - t[w.lo]) * np.linspace(0, 1, m))
        np.testing.assert_allclose(got, want, atol=1e-9)
        assert fixed.sum() == 2 * ((w.a - w.lo - 1) + (w.hi - w.b))


def test_a_long_maze_route_is_planned_in_windows_and_certified_against_the_cells():
    sc, grid, margin = _maze_pair()
    res = plan(sc, margin=margin, seed=0)
    assert res.settings["windows"] > 1
    assert res.settings["num_middle_points"] > 2 * WINDOW_CORE
    assert res.success
    assert cell_clearance(res.path, grid) >= margin - 1e-9
    # one C2 curve: the not-a-knot spline through start, the middle points and goal
    mid = res.middle_points
    knots = np.r_[complex(*sc.start), mid[:, 0] + 1j * mid[:, 1], complex(*sc.goal)]
    t = res.knots_t
    spline = CubicSpline(t, knots, bc_type="not-a-knot")
    clr = spline_clearance(np.asarray(spline.c), t, np.zeros((0, 3)), squares=sc.square_array,
                           grid=grid)
    assert clr.lower >= margin
    assert res.length == pytest.approx(
        np.abs(np.diff(spline(np.linspace(0, 1, res.settings["num_interpolation_points"])))).sum())


def test_the_same_seed_gives_the_same_windowed_plan():
    sc, _, margin = _maze_pair()
    a, b = plan(sc, margin=margin, seed=5), plan(sc, margin=margin, seed=5)
    np.testing.assert_array_equal(a.middle_points, b.middle_points)


def test_a_time_limit_answers_with_a_certified_path_or_timeout_never_stopped():
    sc, grid, margin = _maze_pair()
    full = plan(sc, margin=margin, seed=0)
    for limit in (1e-3, 0.05):
        res = plan(sc, margin=margin, seed=0, time_limit=limit)
        assert res.status in (PlanStatus.OK, PlanStatus.TIMEOUT)
        assert res.iterations < full.iterations
        if res.status == PlanStatus.OK:
            assert res.success and "time_limit" in res.message
            assert cell_clearance(res.path, grid) >= margin - 1e-9
        else:
            assert not res.success and "time_limit" in res.message
    # a limit that is not reached changes nothing
    res = plan(scenes.get("1a"), seed=0, time_limit=60.0)
    assert res.length == plan(scenes.get("1a"), seed=0).length


def test_a_certificate_that_cannot_end_by_the_limit_is_not_started(monkeypatch):
    # a long curve whose certificate (by the reserve's estimate) would end past the limit
    # answers "timeout" at once, within the limit, instead of a late success
    from mpa_planner.core import deadline

    sc, grid, margin = _maze_pair()
    monkeypatch.setattr(deadline, "CERTIFY_SECONDS_PER_SAMPLE", 10.0)  # (any M: hours)
    t0 = time.perf_counter()
    res = plan(sc, margin=margin, seed=0, time_limit=2.0)
    took = time.perf_counter() - t0
    assert res.status == PlanStatus.TIMEOUT and not res.success
    assert res.settings["windows"] > 1 and "time_limit" in res.message
    assert took < 2.0 + 0.1
    clock = deadline.Deadline(1.0, None)
    monkeypatch.setattr(deadline, "CERTIFY_SECONDS_PER_SAMPLE", 1e-4)
    assert clock.can_certify(1000) and not clock.can_certify(20_000)


def test_a_route_whose_time_is_up_keeps_the_rest_of_its_chain_unshortened():
    # the line-of-sight shortcut asks the plan's clock: once it is up the rest of the chain of
    # cells is the route as it is (its grid steps keep the margin), so the set-up ends in time
    from mpa_planner.core import route_polish
    from mpa_planner.core.route import find_route

    sc, grid, margin = _maze_pair()
    full = find_route(sc, margin)
    chain = full.chain
    asked = []

    def up():
        asked.append(len(asked))
        return True

    cut = find_route(sc, margin, expired=up)
    assert cut.found and asked == [0]  # asked once, after the first points kept
    kept = route_polish.SHORTCUT_CLOCK_EVERY
    tail = len(cut.path) - kept  # the rest: the chain's own points, from where it stopped
    assert np.array_equal(cut.path[kept:], chain[len(chain) - tail:])
    assert np.array_equal(cut.path[:kept], full.path[:kept])
    assert len(cut.path) > len(full.path) and cut.length >= full.length
    assert cell_clearance(cut.path, grid) >= margin - 1e-9
    never = find_route(sc, margin, expired=lambda: False)
    assert np.array_equal(never.path, full.path)


def test_time_limit_is_validated():
    with pytest.raises(ValueError, match="time_limit"):
        plan(scenes.get("1a"), time_limit=-1.0)


def test_the_clearance_of_a_curve_deep_in_a_wall_stays_a_lower_bound():
    # a curve across a solid block of cells: the search stops refining, its bound stays certified
    data = np.zeros((60, 60), dtype=np.int8)
    data[10:50, 10:50] = 100
    grid = map_from_grid(data, 0.1)
    t = np.array([0.0, 1.0])
    coef = np.array([[0.0], [0.0], [5.0 + 0.3j], [0.5 + 3.0j]])  # a line through the block
    clr = spline_clearance(coef, t, np.zeros((0, 3)), squares=grid.exposed_squares(), grid=grid)
    assert clr.lower <= clr.upper < 0


def test_the_callback_sees_the_whole_curve_and_counts_iterations_across_windows():
    sc, _, margin = _maze_pair()
    seen, models = [], []

    class Watch(PlanObserver):
        def __call__(self, it, best_cost, best_x):
            seen.append((it, len(best_x)))

        def measured_by(self, cost):
            models.append(cost)

    res = plan(sc, margin=margin, seed=0, callback=Watch())
    n = res.settings["num_middle_points"]
    assert all(size == 2 * n for _, size in seen)
    its = [it for it, _ in seen]
    assert its == sorted(its) and len(set(its)) == len(its)  # one count across the windows
    assert models and models[-1].length_of(res.middle_points.ravel()) == pytest.approx(res.length)


def test_an_explicit_refine_is_kept_by_a_windowed_plan():
    sc, _, margin = _maze_pair()
    assert plan(sc, margin=margin, seed=0, refine=7).settings["refine"] == 7


def _sweep_windows(sc, margin, costs=None):
    """
    Return a sweep of ``sc``'s windowed plan's route and its windows' ``(PathCost, Pinned)``.

    Each window twice: the stack's costs and their twins, evaluated alone.
    """
    res = plan(sc, margin=margin, seed=0)
    x = res.middle_points.ravel()
    sweep = Sweep(sc, x, res.knots_t, res.settings["num_interpolation_points"])
    made = []
    for w in windows_for(len(x) // 2):
        _, sub_t, m, tangents, xw, fixed = sweep.problem(w, 4)
        scw = sc.with_ends((sweep.knots[w.lo].real, sweep.knots[w.lo].imag),
                           (sweep.knots[w.hi].real, sweep.knots[w.hi].imag))
        pair = [PathCost(scw, len(xw) // 2, m, margin=margin, knots_t=sub_t,
                         end_tangents=tangents, costs=costs, cost_weight=0.0 if costs is None
                         else 1.5) for _ in range(2)]
        made.append(tuple((c, Pinned(c, xw, fixed)) for c in pair))
    return sweep, made


@pytest.mark.parametrize("with_costs", [False, True])
def test_a_stack_of_windows_gives_each_window_its_own_cost(with_costs):
    # the stack's batched maps and one pass over the map's squares against each window's own
    # PathCost (windows of different sizes), on candidates near the route (clear), across walls
    # (violations) and in walls (inf), with and without a cost term; the same evaluations
    # counted and the same cheapest certified candidate kept
    from mpa_planner.core.costfield import CostField

    sc, _, margin = _maze_pair()
    costs = CostField.from_distance(sc, margin) if with_costs else None
    _, made = _sweep_windows(sc, margin, costs)
    group = window_stacks(len(made))[0]
    subs = [made[k][0][1] for k in group]
    alone = [made[k][1][1] for k in group]
    stack = WindowStack(subs)
    assert stack.stacked and len(stack) == len(group) > 1
    assert len({s.cost.num_interpolation_points for s in subs}) > 1  # padded to the largest
    rng = np.random.default_rng(1)
    guesses = stack.pad([s.free(s._x) for s in subs])
    for k, spread in ((1, 0.0), (6, 0.02), (6, 0.3), (3, 2.0)):
        X = np.repeat(guesses, k, axis=0) + rng.normal(0, spread, (len(subs) * k, stack.dim))
        got = stack(X)
        want = np.concatenate([s(X[i * k:(i + 1) * k, :s.dim]) for i, s in enumerate(alone)])
        np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
        fin = np.isfinite(want)
        np.testing.assert_allclose(got[fin], want[fin], rtol=1e-9)
        assert fin.all() if spread <= 0.02 else (fin.any() if spread < 1 else not fin.all())
        # a subset of the windows: rows by the windows named
        which = np.arange(len(subs))[::2]
        part = stack(np.vstack([X[i * k:(i + 1) * k] for i in which]), which)
        np.testing.assert_allclose(part, np.concatenate([got[i * k:(i + 1) * k] for i in which]))
        for i in which:  # the twins see what the part saw
            alone[i](X[i * k:(i + 1) * k, :alone[i].dim])
    for s, a in zip(subs, alone):
        assert s.cost.evaluations == a.cost.evaluations
        assert s.cost.best.cost == pytest.approx(a.cost.best.cost, rel=1e-9)
        np.testing.assert_array_equal(s.cost.best.x, a.cost.best.x)


def test_window_stacks_group_windows_that_share_no_point():
    for count in (1, 2, 3, 7, 64, 65, 200):
        groups = window_stacks(count, size=8)
        assert sorted(k for g in groups for k in g) == list(range(count))
        for g in groups:
            assert len(g) <= 8 and all(b - a >= 2 for a, b in zip(g, g[1:]))
    # windows two apart touch no point of each other: moving points and contexts disjoint
    wins = windows_for(300)
    for w, v in zip(wins, wins[2:]):
        assert w.hi < v.lo


def test_a_stacked_sweep_plans_what_a_window_by_window_sweep_plans(monkeypatch):
    # the same maze with windows optimised side by side (MPA's independent populations) and
    # one at a time: both certified against the cells, lengths within a percent
    import dataclasses

    from mpa_planner.core import optimizers

    sc, grid, margin = _maze_pair()
    stacked = plan(sc, margin=margin, seed=2)
    monkeypatch.setitem(optimizers.OPTIMIZERS, "mpa",
                        dataclasses.replace(optimizers.OPTIMIZERS["mpa"], independent=False))
    alone = plan(sc, margin=margin, seed=2)
    # a route of fewer windows than STACKED_FROM runs them one at a time, as without stacks
    from mpa_planner.core import planner

    monkeypatch.undo()
    monkeypatch.setattr(planner, "STACKED_FROM", stacked.settings["windows"] + 1)
    np.testing.assert_array_equal(plan(sc, margin=margin, seed=2).middle_points,
                                  alone.middle_points)
    for r in (stacked, alone):
        assert r.success and cell_clearance(r.path, grid) >= margin - 1e-9
    assert stacked.length == pytest.approx(alone.length, rel=0.01)
    assert not np.array_equal(stacked.middle_points, alone.middle_points)


def _stack_at(sc, x, knots_t, samples, margin):
    """Return the WindowStack of the first colour of windows of knots ``x`` and its guesses."""
    sweep = Sweep(sc, x, knots_t, samples)
    wins = windows_for(len(x) // 2)
    subs = []
    for k in window_stacks(len(wins))[0]:
        scw, sub_t, m, tangents, xw, fixed = sweep.problem(wins[k], 4)
        cost = PathCost(scw, len(xw) // 2, m, margin=margin, knots_t=sub_t,
                        end_tangents=tangents)
        subs.append(Pinned(cost, xw, fixed))
    stack = WindowStack(subs)
    return stack, stack.pad([s.free(s._x) for s in subs])


def test_a_stacks_gradient_is_its_length_s_where_clear_and_descends_where_not():
    sc, grid, margin = _maze_pair()
    res = plan(sc, margin=margin, seed=0)
    x, knots_t = res.middle_points.ravel(), res.knots_t
    samples = res.settings["num_interpolation_points"]
    # the same knots on a map of the same size with one occupied cell in a corner the route
    # keeps away from: the cost is the windows' lengths alone, and the gradient is theirs
    # (central differences)
    cells = np.zeros(grid.occupied.shape, np.int8)
    cells[0, -1] = 100
    empty = map_from_grid(cells, grid.resolution, grid.origin)
    free = Scene(sc.start, sc.goal, (), empty.bounds, grid=empty)
    stack, X = _stack_at(free, x, knots_t, samples, margin)
    which = np.arange(len(stack))
    assert stack.stacked and all(s.terms(x_[None, :s.dim]).violation[0] == 0
                                 for s, x_ in zip(stack.subs, X))
    g = stack.gradient(X, which)
    assert g.shape == X.shape and np.all(g[np.arange(X.shape[1]) >= np.array(
        stack.dims)[:, None]] == 0)  # padding: no gradient
    rng = np.random.default_rng(0)
    for _ in range(3):
        u = rng.standard_normal(X.shape) * (np.arange(X.shape[1]) < np.array(stack.dims)[:, None])
        fd = (stack(X + 1e-6 * u, which) - stack(X - 1e-6 * u, which)) / 2e-6
        np.testing.assert_allclose((g * u).sum(axis=1), fd, rtol=1e-5)
    # on the maze, knots shaken: in every window whose curve now cuts the walls' margin (and
    # no knot is in it), a step down the gradient lowers the cost
    shaken = x + rng.normal(0.0, 0.05 * grid.resolution, x.shape)
    stack, X = _stack_at(sc, shaken, knots_t, samples, margin)
    f0 = stack(X, which)
    cut = np.isfinite(f0) & np.array([s.terms(x_[None, :s.dim]).violation[0] > 0
                                      for s, x_ in zip(stack.subs, X)])
    assert cut.sum() >= 3
    g = stack.gradient(X, which)
    step = -1e-6 * g / np.linalg.norm(g, axis=1)[:, None]
    assert np.all(stack(X + step, which)[cut] < f0[cut])
    # with a traversal cost the stack has no gradient (the refinement's Gaussian steps alone)
    from mpa_planner.core.costfield import CostField

    costs = CostField.from_distance(sc, margin)
    _, made = _sweep_windows(sc, margin, costs)
    assert WindowStack([made[k][0][1] for k in window_stacks(len(made))[0]]).gradient(
        X[:1], [0]) is None


def test_a_stacks_optimiser_runs_only_on_the_windows_the_refinement_leaves_infinite(monkeypatch):
    # refine_first: every window refined from its seed; MPA (then a second refinement) only on
    # the windows whose cost is still infinite (a middle point in a wall), evaluated by theirs
    from mpa_planner.core import optimise as op
    from mpa_planner.core.optimizers import OPTIMIZERS

    sc, grid, margin = _maze_pair()
    res = plan(sc, margin=margin, seed=0)
    stack, guesses = _stack_at(sc, res.middle_points.ravel(), res.knots_t,
                               res.settings["num_interpolation_points"], margin)
    spec = OPTIMIZERS["mpa"]
    calls = []

    def minimize(fun, lower, upper, **kw):
        calls.append(kw["num_populations"])
        return spec.minimize(fun, lower, upper, **kw)

    import dataclasses
    monkeypatch.setitem(OPTIMIZERS, "mpa", dataclasses.replace(spec, minimize=minimize))
    run = op.optimise_stack(stack, "mpa", {}, 6, 20, np.random.default_rng(0), guesses, 30,
                            None, stall=5, refine_first=True)
    assert calls == []  # the seeds' windows are all finite: refined only
    f0, f = stack(guesses), stack(run.x)
    assert np.all(np.isfinite(f)) and np.all(f <= f0)
    # one window's middle point moved into a wall, and a refinement that moves nothing
    bad = guesses.copy()
    wall = grid.cell_centres(*np.argwhere(grid.occupied)[[len(np.argwhere(grid.occupied)) // 2]].T)
    s = 1
    bad[s, 2:4] = wall[0]
    assert np.isinf(stack(bad)[s]) and np.isfinite(np.delete(stack(bad), s)).all()
    real_refine = op.refine_population
    first = []

    def refine(fun, starts, rng, **kw):
        if not first:  # the first pass leaves every start where it is
            first.append(True)
            from scipy.optimize import OptimizeResult
            fs = np.asarray(fun(starts, np.arange(len(starts))), float)
            return OptimizeResult(x=starts.copy(), fun=fs, nfev=len(starts), nit=1,
                                  history=np.array([fs.sum()]), status=0)
        return real_refine(fun, starts, rng, **kw)

    monkeypatch.setattr(op, "refine_population", refine)
    seen = []
    real_call = WindowStack.__call__
    monkeypatch.setattr(WindowStack, "__call__",
                        lambda self, X, which=None: seen.append(None if which is None else
                                                                tuple(np.atleast_1d(which)))
                        or real_call(self, X, which))
    run = op.optimise_stack(stack, "mpa", {}, 6, 20, np.random.default_rng(0), bad, 30, None,
                            stall=5, refine_first=True)
    assert calls == [1]  # one population: the one window left infinite
    full = tuple(range(len(stack)))
    after = seen[len(seen) - seen[::-1].index(full):]  # past the first pass's evaluations
    assert after and all(w == (s,) for w in after)
    np.testing.assert_array_equal(np.delete(run.x, s, axis=0), np.delete(bad, s, axis=0))
