"""
``plan()``, ``plan_through()``, ``evaluate()`` and ``prepare()``: the public entry points.

A plan is a short pipeline: its arguments resolved and validated once (:mod:`.plan_args`), a
route (:mod:`.route`), the problem's size (:mod:`.sizing`), the seed and the cost
(:mod:`.seeding`, :class:`~mpa_planner.core.objective.PathCost`), one optimiser run
(:mod:`.optimise`), the final certificate (:mod:`.certify`) and the result (:mod:`.result`). On
a map with the default settings it runs as quick attempts first (:func:`_quick_then_full`); a
very long route is planned in windows (:func:`_plan_windows`); a time limit is a
:class:`~mpa_planner.core.deadline.Deadline` over the caller's callback.
"""

from __future__ import annotations

import time

import numpy as np

from .certify import build_result, curve_result
from .deadline import Deadline, WindowShares, clock_of
from .objective import PathCost
from .observer import Offset, tell_measure
from .optimise import GRID_STALL_ITERATIONS, optimise, optimise_stack
from .optimizers import OPTIMIZERS
from .plan_args import (ALGORITHMS, PlanArgs, check_positive, resolve, seeded,
                        with_costs)
from .presets import DEFAULT_COST_WEIGHT, PRESETS
from .result import PlanResult, PlanStatus, at_goal, finished, unreachable
from .route import disconnected_on_cells, find_route, prepare_routes
from .scene import InvalidValueError, Scene, points_array
from .seeding import (FLANK_CELLS, chord_parameters, clearance_estimate, route_guess,
                      seed_points)
from .sizing import MIN_SAMPLES_PER_PIECE, Size, size_for
from .window_stack import WindowStack
from .windows import (STACKED_FROM, Pinned, Sweep, WholeCurve, whole_spline, window_stacks,
                      windows_for)

__all__ = ["plan", "plan_through", "evaluate", "prepare", "PlanResult", "PlanStatus", "PRESETS",
           "ALGORITHMS", "DEFAULT_COST_WEIGHT"]

#: the certified objective plans with the margin grown by this fraction of the bounds' diagonal
#: (scenes without a map)
PLANNING_SLACK = 1e-4
#: ... and on a map by this fraction of a cell (the diagonal's share was 0.07 cell on a 512 x 512
#: map, 0.14 on 1024 x 1024: a margin that much wider at every turn, 1-1.3 % of a maze's length)
PLANNING_SLACK_CELLS = 0.02
#: the quick attempts on a grid route (the default preset, agents and iterations not given):
#: agents and optimiser iterations
GRID_QUICK_AGENTS = 10
GRID_QUICK_ITERATIONS = 80
#: a tighter flank (cells) around the turns, for the second attempt: a curve that has to turn
#: right behind a door often needs it (as the only flank it cost the maze 1 of 50 pairs and 0.7 %
#: of length, hence second)
TIGHT_FLANK_CELLS = 1.0
#: the attempts on a map, in turn until one certifies a path: (agents, iterations, flank cells),
#: None for the preset's budget
GRID_ATTEMPTS = (
    (GRID_QUICK_AGENTS, GRID_QUICK_ITERATIONS, FLANK_CELLS),
    (GRID_QUICK_AGENTS, GRID_QUICK_ITERATIONS, TIGHT_FLANK_CELLS),
    (None, None, FLANK_CELLS),
)
#: ... the seed's brief refinement ends at a gain of at most this (the final one polishes)
SEED_STALL_TOL = 1e-3
#: refinement iterations a window at least
WINDOW_REFINE = 40
#: a window's optimiser and refinement end once its cost improved by at most this much of itself
#: in the stall's iterations (1e-3: x0.69 the time, +0.85 % length, median of 8 MovingAI pairs
#: with no limit; not taken)
WINDOW_STALL_TOL = 1e-4
#: a stack of windows' optimiser ends once every window's cost improved by at most
#: WINDOW_STALL_TOL in this many iterations (its refinement, with the windows' gradients, as
#: GRID_STALL_ITERATIONS): there the optimiser's best rarely moves after its first iterations
#: and the refinement does the mending (maze512-4-0, every other of 20 pairs: median time
#: -34 %, median length the same, worst +0.3 %; 1-cell maze and random 40 %: lengths the same)
STACK_OPTIMISER_STALL = 2
#: ... and its refinement (with the windows' gradients) after this many (maze512-1-0 / 4-0 /
#: random512-40-0, every other of 20 pairs, against 5: median time -9 / -12 / -2 %; 8room /
#: 64room / random512-20-0 / maze512-4-0, all 20: -16 / -8 / -6 / -13 %; median lengths the
#: same, worst +0.31 %)
STACK_REFINE_STALL = 3
#: a time-limited plan starts another attempt (GRID_ATTEMPTS) only with this fraction of its
#: limit left (its route is kept, but its seed, windows and certificate take time)
ATTEMPT_TIME_LEFT = 0.1
#: a stack's windows are refined from their seeds first, and the optimiser runs only on those
#: whose cost the refinement leaves infinite (``optimise_stack(refine_first=True)``): on the
#: MovingAI maps the stacks' MPA, run first, ended at its seed in every window (the same lengths
#: without it), and run after the refinement on the windows it left uncertified (their fixed
#: context's violation) it certified none
STACK_REFINE_FIRST = True


def plan(
    scene: Scene,
    algorithm: str | None = None,
    *,
    preset: str = "default",
    seed=None,
    num_agents: int | None = None,
    max_iterations: int | None = None,
    num_middle_points: int | None = None,
    num_interpolation_points: int | None = None,
    penalty: float | None = None,
    margin: float = 0.0,
    objective: str = "certified",
    refine: int | None = None,
    route_seed: bool | None = None,
    path_spacing: float | None = None,
    flank_cells: float | None = None,
    time_limit: float | None = None,
    cost_weight: float | None = None,
    inflation_radius: float | None = None,
    cost_scaling_factor: float | None = None,
    callback=None,
    **options,
) -> PlanResult:
    """
    Plan a path through ``scene``; explicit arguments override the ``preset``.

    ``algorithm``: ``"mpa"`` or ``"pso"``. ``objective``: ``"certified"`` (default:
    plans against the obstacles inflated by ``margin`` with a proof that the whole
    curve clears them) or ``"paper"`` (Eqs 7-13 as they are, samples only).
    ``refine``: iterations of the final vectorised local search (0: none).
    ``route_seed``: seed the first population around a shortest route
    (:mod:`~mpa_planner.core.route`, :mod:`~mpa_planner.core.seeding`); the other
    populations start spread out. ``num_middle_points=None`` (the default preset):
    N from the route's turns; ``num_interpolation_points=None``: M from N.
    When no route exists at the margin (checked whenever a route is needed, and
    always on a map) it returns at once with ``status="unreachable"``; when start and
    goal coincide, at once with the two-pose path there (length 0).
    ``path_spacing`` (m): the returned ``path`` has poses about this far apart along the curve
    (None: twice the M samples); its polyline keeps the margin whenever the plan is feasible.
    ``flank_cells``: on a grid route (N chosen from it), how far (cells) before and after each
    turn a middle point pins the curve (None: FLANK_CELLS, 1.5).
    On a map (the default preset, the certified objective, N, ``num_agents``,
    ``max_iterations`` and ``flank_cells`` not given) the attempts of GRID_ATTEMPTS run in
    turn, from the same seed, until one certifies a path: quick ones (GRID_QUICK_AGENTS agents,
    GRID_QUICK_ITERATIONS iterations) with the usual flank and then a tighter one, and last the
    full budget (``settings["attempts"]``: how many ran).
    ``time_limit`` (s): the answer comes within it, certificate included: the best certified path
    found by then (``status="ok"``, ``message`` says so) or ``status="timeout"``.
    ``callback(iteration, best_cost, best_x)`` after every iteration; returning
    true stops the run (the result then has ``status == "stopped"``). A
    :class:`~mpa_planner.core.observer.PlanObserver` also hears what ``best_x`` is measured by
    (``measured_by(cost)``).
    Extra keyword ``options`` go to the optimiser (MPA: ``fads``, ``p``,
    ``levy_beta``, ``levy_scale``, ``variant``, ``num_populations``, ``init``;
    PSO: ``inertia``, ``inertia_damping``, ``c1``, ``c2``, ``alpha``, ``init``).

    ``cost_weight`` (>= 0): the path's cost adds ``cost_weight * integral of f^2 ds`` (``f^power``
    of a CostField given another ``power``), ``f`` the ground's normalised cost
    (:mod:`~mpa_planner.core.costfield`): ``scene.costs`` (a Nav2
    costmap's), or without them Nav2's inflation formula on the scene's exact distance field
    (``inflation_radius`` m, ``cost_scaling_factor`` 1/m, NAV2_INFLATION by default, the margin as
    the inscribed radius). None: DEFAULT_COST_WEIGHT when the scene has costs (and the preset
    is not ``"paper"``), else 0 (the shortest certified path). The cost shapes the path only: a
    cost-aware plan that cannot be certified is planned again without it.
    """
    if time_limit is not None:  # one clock for every attempt and window of this plan
        callback = Deadline(check_positive("time_limit", time_limit, "s"), callback)
    if not isinstance(scene, Scene):
        raise InvalidValueError("scene", type(scene).__name__, "must be a Scene")
    scene, cost_weight = with_costs(scene, preset, objective, margin, cost_weight,
                                    inflation_radius, cost_scaling_factor)
    args = resolve(preset=preset, algorithm=algorithm, objective=objective, margin=margin,
                   num_agents=num_agents, max_iterations=max_iterations,
                   num_middle_points=num_middle_points,
                   num_interpolation_points=num_interpolation_points, penalty=penalty,
                   refine=refine, route_seed=route_seed, path_spacing=path_spacing,
                   flank_cells=flank_cells, cost_weight=cost_weight, options=options)
    out = _plan_attempts(scene, args, seed, callback)
    if cost_weight > 0 and out.status == PlanStatus.OK and not out.feasible:
        # cost never buys unsafety: the shortest-path plan, certified or not, answers then
        first = out
        out = _plan_attempts(scene, args.but(cost_weight=0.0), seed, callback)
        out.evaluations += first.evaluations
        out.wall_time += first.wall_time
        out.message = (f"the cost-aware plan was not certified ({first.message}); planned "
                       f"without the cost: {out.message}")
        out.settings["cost_weight"] = 0.0
    return out


def _plan_attempts(scene, args: PlanArgs, seed, callback) -> PlanResult:
    """Plan once, or on a map with the default settings in the attempts of GRID_ATTEMPTS."""
    quick = (
        scene.grid is not None and args.preset == "default" and args.objective == "certified"
        and args.algorithm == "mpa" and not args.budget_given
        and args.num_middle_points is None and args.route_seed and not args.flank_given
    )
    if quick:
        return _quick_then_full(scene, args, seed, callback)
    return _plan_once(scene, args, seed, callback, None)


def _quick_then_full(scene, args: PlanArgs, seed, callback) -> PlanResult:
    """
    Plan with each attempt of GRID_ATTEMPTS in turn, from the same seed, until one certifies.

    The result of a later attempt counts the work of all (evaluations, iterations, history,
    wall time); the route found by the first is reused.
    """
    t0 = time.perf_counter()
    if isinstance(seed, np.random.Generator):
        seed = int(seed.integers(0, 2**62))
    else:
        seed = seeded(seed)[1]  # (validated) the same seed for every attempt
    full, clock = PRESETS[args.preset], clock_of(callback)
    done, evaluations, history, routes = 0, 0, [], {}
    base = clock.offset if clock is not None else 0  # (a leg's, in plan_through)
    for k, (agents, iterations, flank) in enumerate(GRID_ATTEMPTS):
        attempt = args.but(
            num_agents=full["num_agents"] if agents is None else agents,
            max_iterations=full["max_iterations"] if iterations is None else iterations,
            flank_cells=float(flank), budget_given=True, flank_given=True,
            automatic_budget=True)
        if clock is not None:  # one clock for all attempts
            clock.offset, later = base + done, clock
        else:  # iterations follow the earlier attempts'
            later = Offset(callback, done) if callback is not None else None
        out = _plan_once(scene, attempt, seed, later, routes)
        evaluations += out.evaluations
        history.append(out.history)
        done += out.iterations
        if out.success or out.status != PlanStatus.OK:
            break
        if clock is not None and clock.left() < ATTEMPT_TIME_LEFT * clock.limit:
            clock.timed_out = True  # no time for another attempt:
            out = finished(out, clock)  # TIMEOUT, nothing certified by then
            break
    out.evaluations = evaluations
    out.history = np.concatenate(history)
    out.iterations = len(out.history)
    out.wall_time = time.perf_counter() - t0
    out.settings["attempts"] = k + 1
    return out


def _plan_once(scene, args: PlanArgs, seed, callback, routes) -> PlanResult:
    """
    One plan with ``args`` (``scene`` checked, the cost resolved): route, size, seed, optimise.

    ``routes``: routes found by earlier attempts on this scene, by (margin, cost weight), kept
    and reused (None: none kept).
    """
    t0 = time.perf_counter()
    scene.check_clear(args.margin)
    rng, seed_used = seeded(seed)
    if np.array_equal(scene.start, scene.goal):
        return at_goal(scene, args.margin, args.objective, args.algorithm, seed_used, t0)
    clock = clock_of(callback)
    route, slack = _route(scene, args, routes, None if clock is None else clock.expired)
    if route is not None and not route.found:
        return unreachable(route, args.margin, args.objective, args.algorithm, seed_used, t0)
    plan_margin = args.margin + slack
    size = size_for(scene, args, route, plan_margin)
    settings = _settings(args, size, route)
    if size.windowed:
        return _plan_windows(scene, args, size, route, plan_margin, rng, callback, t0,
                             seed_used, settings)
    cost, guess = _cost_and_guess(scene, args, size, route, plan_margin, rng)
    tell_measure(callback, cost)
    if clock is not None:
        clock.reserve_for(size.n_int)
    run = optimise(cost, args.algorithm, _run_options(args, route), args.num_agents,
                   args.max_iterations, rng, guess, route is not None and route.on_grid,
                   size.refine, callback, stall=_stall(args, route))
    x = _best_certified(cost, run.x) if args.safeguards else run.x
    out = build_result(
        scene, cost, x, history=run.history, evaluations=run.nfev,
        iterations=len(run.history), wall_time=time.perf_counter() - t0, seed=seed_used,
        algorithm=args.algorithm, status=run.status,
        message=run.message if run.status == PlanStatus.OK else "stopped by callback",
        settings=dict(settings, refine=size.refine, **_scalar_options(run.options)),
        path_spacing=args.path_spacing, margin=args.margin)
    return finished(out, clock)


def _route(scene, args: PlanArgs, routes, expired=None):
    """
    Return ``(route or None, planning slack m)``; a route that is not found: unreachable.

    Certified: plan a hair wider than asked, so that the optimum of the penalty (which sits on
    the boundary, often a hair inside it) still keeps the margin asked for; the route is found
    at that margin (its points are seeds) unless only the margin asked for lets it through. A
    new map is first asked whether its free cells join start and goal at all (before its
    distance field). ``expired``: the plan's clock, which cuts a grid route's shortcuts short.
    """
    if scene.grid is not None and not scene.grid.has_lattice:
        cut = disconnected_on_cells(scene)
        if cut is not None:
            return cut, 0.0
    slack = _planning_slack(scene, args.margin) if args.safeguards else 0.0
    if not (args.route_seed or args.num_middle_points is None or scene.grid is not None):
        return None, slack

    def route_at(m):
        key = (m, args.cost_weight)
        if routes is not None and key in routes:
            return routes[key]
        found = find_route(scene, m, args.cost_weight, expired)
        if routes is not None:
            routes[key] = found
        return found

    route = route_at(args.margin + slack)
    if not route.found and slack > 0:
        slack = 0.0
        route = route_at(args.margin)
    return route, slack


def _settings(args: PlanArgs, size: Size, route) -> dict:
    """Return the result's ``settings``: what the plan ran with."""
    return dict(preset=args.preset, attempts=1, num_agents=args.num_agents,
                max_iterations=args.max_iterations, num_middle_points=size.n_mid,
                num_interpolation_points=size.n_int, penalty=float(args.penalty),
                route_seed=args.route_seed, route=route.method.value if route else "none",
                flank_cells=args.flank_cells, cost_weight=args.cost_weight,
                seed_points=size.seed_kind or "none")


def _cost_and_guess(scene, args: PlanArgs, size: Size, route, plan_margin, rng):
    """Return ``(PathCost, the seed's middle points (2N,) or None)`` of a plan in one piece."""
    knots_t, starts = None, None
    if args.route_seed:
        starts = ([size.grid_points] if size.grid_points is not None
                  else seed_points(scene, route, size.n_mid, plan_margin))
        if route.on_grid:  # legs and turns: chord-length knots
            knots_t = chord_parameters(scene, starts[-1])
    cost = PathCost(scene, size.n_mid, size.n_int, penalty=args.penalty, margin=plan_margin,
                    objective=args.objective, knots_t=knots_t, costs=scene.costs,
                    cost_weight=args.cost_weight)
    if not args.route_seed:
        return cost, None
    return cost, route_guess(cost, starts, rng, stall_iterations=_stall(args, route),
                             stall_tol=SEED_STALL_TOL)


def _run_options(args: PlanArgs, route, windowed: bool = False) -> dict:
    """Return the optimiser's options; on a grid route one population (see GRID_SEED_NOISE)."""
    opts = dict(args.options)
    seeded_on_grid = windowed or (args.route_seed and route is not None and route.on_grid)
    if seeded_on_grid and OPTIMIZERS[args.algorithm].populations \
            and "num_populations" not in args.given_options:
        opts["num_populations"] = 1
    return opts


def _stall(args: PlanArgs, route) -> int | None:
    """
    Return the iterations without progress that end the runs, or None (they run their budget).

    GRID_STALL_ITERATIONS for the planner's own budget on a grid route with the safeguards; and
    for a straight route with length alone the objective (its seed is the exact optimum).
    """
    on_grid = route is not None and route.on_grid and args.route_seed
    if args.automatic_budget and on_grid and PRESETS[args.preset]["safeguards"]:
        return GRID_STALL_ITERATIONS
    if args.automatic_budget or not args.route_seed or args.budget_given:
        return None
    if _straight(route, args.cost_weight) and PRESETS[args.preset]["safeguards"]:
        return GRID_STALL_ITERATIONS
    return None


def _straight(route, cost_weight: float) -> bool:
    """Whether the route is the segment from start to goal and length alone is the objective."""
    return route is not None and route.found and len(route.path) == 2 and cost_weight == 0


def _best_certified(cost: PathCost, x) -> np.ndarray:
    """
    Return ``x``, or the best agent certified clear on the way if ``x`` is not.

    A penalty method ends on the boundary, often a hair inside it: the shortest agent that was
    certified clear (V == 0) on the way wins then.
    """
    best = cost.best.x  # (see objective.BestCertified)
    if best is None or _certified(cost.terms(np.asarray(x, float)[None, :])):
        return x
    return best


def _certified(t) -> bool:
    """Whether the one agent of terms ``t`` is certified clear (V == 0, a finite cost)."""
    return t.violation[0] == 0.0 and bool(np.isfinite(t.cost[0]))


def _scalar_options(used: dict) -> dict:
    """Return the optimiser options for ``settings``: scalars as they are, arrays as "array"."""
    return {k: (v if isinstance(v, (str, int, float)) else "array") for k, v in used.items()}


def plan_through(legs, callback=None, **kwargs) -> PlanResult:
    """
    Plan one path through consecutive scenes ``legs`` (each leg starts where the last one ended).

    Every leg is :func:`plan` with the same ``kwargs`` (and a seed drawn from ``seed``); the result
    joins them: ``path`` the legs' paths end to end (each joint once), ``length`` and the counts
    summed, ``min_clearance`` and ``path_clearance`` the least, ``middle_points`` every leg's with
    the via points between them, ``feasible`` only when every leg is. The first leg that does not
    succeed ends the run; its ``status`` and (prefixed with the leg) ``message`` are the result's.
    ``callback(iteration, best_cost, best_x)`` sees the iterations counted across the legs.
    """
    legs = list(legs)
    if not legs or not all(isinstance(sc, Scene) for sc in legs):
        raise InvalidValueError("legs", legs, "must be a non-empty sequence of Scene")
    for i in range(1, len(legs)):
        if not np.allclose(legs[i].start, legs[i - 1].goal, rtol=0.0, atol=1e-9):
            raise InvalidValueError(
                f"legs[{i}].start", tuple(legs[i].start), "must be where the leg before ends"
            )
    t0 = time.perf_counter()
    rng, seed_used = seeded(kwargs.pop("seed", None))
    limit = kwargs.pop("time_limit", None)
    if limit is not None:  # one clock for all legs
        callback = Deadline(check_positive("time_limit", limit, "s"), callback)
    done_iterations = 0
    leg_callback = callback if isinstance(callback, Deadline) else Offset(callback)
    results = []
    for sc in legs:
        leg_callback.offset = done_iterations  # iterations follow the earlier legs'
        res = plan(sc, seed=int(rng.integers(0, 2**62)),
                   callback=None if callback is None else leg_callback, **kwargs)
        results.append(res)
        done_iterations += res.iterations
        if not res.success:
            break
    return _joined(legs, results, t0, seed_used)


def _joined(legs, results, t0, seed_used) -> PlanResult:
    """Return the PlanResult of the legs' ``results`` end to end (see :func:`plan_through`)."""
    last = results[-1]
    paths = [results[0].path] + [r.path[1:] for r in results[1:]]
    middle = [results[0].middle_points]
    for sc, r in zip(legs[1:], results[1:]):
        middle += [np.asarray(sc.start, float)[None, :], r.middle_points]
    failed = not last.success
    message = f"leg {len(results)} of {len(legs)}: {last.message}" if failed else last.message
    return PlanResult(
        length=float(sum(r.length for r in results)),
        cost=float(sum(r.cost for r in results)),
        violation=float(sum(r.violation for r in results)),
        feasible=all(r.feasible for r in results) and len(results) == len(legs),
        min_clearance=float(min(r.min_clearance for r in results)),
        middle_points=np.vstack(middle),
        path=np.vstack(paths) if not failed else last.path,
        path_clearance=float(min(r.path_clearance for r in results)),
        inside_bounds=all(r.inside_bounds for r in results),
        history=np.concatenate([r.history for r in results]),
        evaluations=int(sum(r.evaluations for r in results)),
        iterations=int(sum(r.iterations for r in results)),
        wall_time=time.perf_counter() - t0,
        seed=seed_used,
        algorithm=last.algorithm,
        objective=last.objective,
        margin=last.margin,
        status=last.status,
        message=message,
        settings=dict(last.settings, legs=len(legs)),
        traversal_cost=float(sum(r.traversal_cost for r in results)),
    )


class _SweepRun:
    """What the windows of a sweep add up to: iterations, evaluations, V, the last status."""

    def __init__(self):
        self.history, self.nfev, self.violation, self.finite = [], 0, 0.0, True
        self.status, self.message, self.options = PlanStatus.OK, "", None

    @property
    def iterations(self) -> int:
        return sum(map(len, self.history))


def _plan_windows(scene, args: PlanArgs, size: Size, route, plan_margin, rng, callback, t0,
                  seed, settings) -> PlanResult:
    """
    Plan a long grid route window by window (:mod:`~mpa_planner.core.windows`).

    From the route's points, every window runs the optimiser and its share of the refinement
    (at least WINDOW_REFINE a window unless ``refine`` was given) on its own sub-problem, seeded
    at the current points; then the whole spline is certified.
    """
    x0 = size.grid_points
    sweep = Sweep(scene, x0, chord_parameters(scene, x0), size.n_int)
    wins = windows_for(len(x0) // 2)
    floor = 0 if args.refine_given else WINDOW_REFINE
    refine_w = max(floor, int(np.ceil(size.refine / len(wins)))) if size.refine else 0
    clock = clock_of(callback)
    if clock is not None:
        clock.reserve_for(size.n_int)
    tell_measure(callback, WholeCurve(scene, sweep.knots_t, size.n_int))  # what best_x means
    shares = WindowShares(clock, len(wins)) if clock is not None else None
    run, opts = _SweepRun(), _run_options(args, route, windowed=True)
    run.options = opts
    stacked = OPTIMIZERS[args.algorithm].independent and len(wins) >= STACKED_FROM
    done = 0
    for group in (window_stacks(len(wins)) if stacked else ([k] for k in range(len(wins)))):
        if clock is not None and clock.expired():  # the rest keep their seed
            run.status = PlanStatus.STOPPED
            break
        if len(group) == 1:
            _run_window(scene, args, sweep, wins[group[0]], done, len(wins), plan_margin, opts,
                        rng, route, refine_w, callback, shares, run)
        else:
            _run_stack(scene, args, sweep, [wins[k] for k in group], done, len(wins),
                       plan_margin, opts, rng, route, refine_w, callback, shares, run)
        done += len(group)
        if run.status != PlanStatus.OK:
            break
    return _sweep_result(scene, args, sweep, size, run, t0, seed, settings, len(wins), clock)


def _window_cost(scene, args, sweep, w, plan_margin, spline=None):
    """
    Return ``(PathCost, Pinned, x)`` of window ``w``'s sub-problem (``x`` its points now).

    ``spline``: the sweep's whole spline now (:meth:`~mpa_planner.core.windows.Sweep.spline`).
    """
    sc, sub_t, m_w, tangents, xw, fixed = sweep.problem(w, MIN_SAMPLES_PER_PIECE, spline)
    cost = PathCost(sc, len(xw) // 2, m_w, penalty=args.penalty, margin=plan_margin,
                    knots_t=sub_t, end_tangents=tangents, costs=scene.costs,
                    cost_weight=args.cost_weight)
    return cost, Pinned(cost, xw, fixed), xw


def _run_stack(scene, args, sweep, ws, done, count, plan_margin, opts, rng, route, refine_w,
               callback, shares, run: _SweepRun) -> None:
    """
    Optimise windows ``ws`` (disjoint, none another's context) of ``sweep`` at once.

    One :class:`~mpa_planner.core.window_stack.WindowStack` of their sub-problems, one refinement
    of them all and an optimiser run (one population a window) on those it leaves infinite
    (``optimise_stack(refine_first=STACK_REFINE_FIRST)``); then each window as
    :func:`_run_window` ends one. ``done``: windows of the sweep run before.
    """
    spline = sweep.spline()
    made = [_window_cost(scene, args, sweep, w, plan_margin, spline) for w in ws]
    stack = WindowStack([sub for _, sub, _ in made])
    offset = run.iterations

    def whole(it, total, X):
        x = sweep.x.copy()  # the caller sees the whole curve's middle points
        for w, (_, sub, _), xs in zip(ws, made, stack.unpad(X)):
            x[2 * w.lo:2 * (w.hi - 1)] = sub.full(xs)
        return callback(offset + it, total, x)

    mpa_cb, refine_cb = (None if callback is None else whole), None
    if shares is not None:
        mpa_cb, refine_cb = shares.begin(done, whole, size=len(ws))
    guesses = stack.pad([sub.free(xw) for _, sub, xw in made])
    r = optimise_stack(stack, args.algorithm, opts, args.num_agents, args.max_iterations, rng,
                       guesses, refine_w, mpa_cb, stall=_stall(args, route),
                       refine_callback=refine_cb, stall_tol=WINDOW_STALL_TOL,
                       optimiser_stall=STACK_OPTIMISER_STALL, refine_stall=STACK_REFINE_STALL,
                       refine_first=STACK_REFINE_FIRST)
    for w, (cost, sub, _), xs in zip(ws, made, stack.unpad(r.x)):
        _accept_window(args, sweep, w, cost, sub.full(xs), run)
    _ended(run, r, shares, count)


def _accept_window(args, sweep, w, cost, x, run: _SweepRun) -> None:
    """Put window ``w``'s points ``x`` into ``sweep`` (its best certified where ``x`` is not)."""
    t = cost.terms(x[None, :])
    if args.safeguards and cost.best.x is not None and not _certified(t):
        x = cost.best.x  # (see _best_certified)
        t = cost.terms(x[None, :])
    sweep.accept(w, x)
    run.violation += float(t.violation[0])
    run.finite &= bool(np.isfinite(t.cost[0]))


def _ended(run: _SweepRun, r, shares, count) -> None:
    """Add an optimiser run ``r`` of one window or a stack to ``run``: work, status, message."""
    status, message = r.status, r.message
    if shares is not None:
        status = PlanStatus.STOPPED if shares.stopped else PlanStatus.OK
        if shares.cut:
            message = (f"time-limited: each of {count} windows had its share of the time "
                       f"left ({shares.cut} runs ended by it)")
    run.history.append(r.history)
    run.nfev += r.nfev
    run.status, run.message, run.options = status, message, r.options


def _run_window(scene, args, sweep, w, k, count, plan_margin, opts, rng, route, refine_w,
                callback, shares, run: _SweepRun) -> None:
    """Optimise window ``w`` (``k`` windows of ``count`` ran before); add its work to ``run``."""
    cost, sub, xw = _window_cost(scene, args, sweep, w, plan_margin)
    done = run.iterations

    def whole(it, best_cost, best_x):
        x = sweep.x.copy()  # the caller sees the whole curve's middle points
        x[2 * w.lo:2 * (w.hi - 1)] = sub.full(best_x)
        return callback(done + it, best_cost, x)

    mpa_cb, refine_cb = (None if callback is None else whole), None
    if shares is not None:
        mpa_cb, refine_cb = shares.begin(k, whole)
    r = optimise(sub, args.algorithm, opts, args.num_agents, args.max_iterations, rng,
                 sub.free(xw), route.on_grid, refine_w, mpa_cb, stall=_stall(args, route),
                 refine_callback=refine_cb, stall_tol=WINDOW_STALL_TOL)
    _accept_window(args, sweep, w, cost, sub.full(r.x), run)
    _ended(run, r, shares, count)


def _sweep_result(scene, args, sweep, size, run: _SweepRun, t0, seed, settings, count, clock):
    """Return the certified PlanResult of the whole spline of a sweep."""
    spline = whole_spline(sweep.knots_t, sweep.knots)
    samples = spline(np.linspace(0.0, 1.0, size.n_int))
    length = float(np.abs(np.diff(samples)).sum())
    traversal = (scene.costs.integral(np.column_stack([samples.real, samples.imag]))
                 if args.cost_weight > 0 else 0.0)
    history = np.concatenate(run.history) if run.history else np.zeros(0)
    cost = (length * (1.0 + args.penalty * run.violation) + args.cost_weight * traversal
            if run.finite else np.inf)
    if clock is not None and not clock.can_certify(size.n_int):
        clock.timed_out = True  # the certificate of this long curve would end past the limit
        return finished(_uncertified(args, sweep, samples, length, cost, run, history, t0, seed,
                                     dict(settings, windows=count, refine=size.refine)), clock)
    out = curve_result(
        scene, np.asarray(spline.c), sweep.knots_t, samples, sweep.x, length=length, cost=cost,
        violation=run.violation, objective="certified", margin=args.margin, history=history,
        evaluations=run.nfev, iterations=len(history), wall_time=time.perf_counter() - t0,
        seed=seed, algorithm=args.algorithm, status=run.status,
        message=run.message if run.status == PlanStatus.OK else "stopped by callback",
        settings=dict(settings, windows=count, refine=size.refine,
                      **_scalar_options(run.options)),
        path_spacing=args.path_spacing)
    return finished(out, clock)


def _uncertified(args, sweep, samples, length, cost, run, history, t0, seed, settings):
    """Return the PlanResult of a sweep's curve left without its certificate (not feasible)."""
    return PlanResult(
        length=length, cost=cost, violation=run.violation, feasible=False,
        min_clearance=-np.inf, middle_points=sweep.x.reshape(-1, 2).copy(),
        path=np.column_stack([samples.real, samples.imag]), path_clearance=-np.inf,
        inside_bounds=False, history=history, evaluations=run.nfev, iterations=len(history),
        wall_time=time.perf_counter() - t0, seed=seed, algorithm=args.algorithm,
        objective="certified", margin=args.margin, status=run.status,
        message="no time left to certify the curve", settings=settings,
        knots_t=np.array(sweep.knots_t, float))


def _planning_slack(scene, margin: float) -> float:
    """
    How much wider than the margin the certified objective plans (m).

    ``PLANNING_SLACK`` of the bounds' diagonal, on a map ``PLANNING_SLACK_CELLS`` of a cell; at
    most half the room that start and goal have beyond the margin (the path must leave them).
    """
    slack = (PLANNING_SLACK * float(np.hypot(*(scene.upper - scene.lower))) if scene.grid is None
             else PLANNING_SLACK_CELLS * scene.grid.resolution)
    ends = np.array([scene.start, scene.goal])
    room = float(np.min(clearance_estimate(scene, ends))) - margin
    return float(np.clip(0.5 * room, 0.0, slack))


def prepare(grid, margin: float = 0.0, *, costs=None, cost_weight: float | None = None,
            bounds=None, routes: bool = True) -> None:
    """
    Build ahead what plans on the map ``grid`` at ``margin`` will need (a map just received).

    Its clearance lattice and exposed squares (what checking a start, a goal or a path needs),
    and with ``routes`` the route structures at the margin the default preset plans at
    (the margin and the planning slack that a start and goal with room get, for scenes of
    ``bounds``, the map's own by default), weighed by ``costs`` (a
    :class:`~mpa_planner.core.costfield.CostField`) as :func:`plan` would weigh them
    (``cost_weight`` None: DEFAULT_COST_WEIGHT with costs). Plans on that map then find them
    built; their results are the same.
    """
    grid.clearance_lattice()
    grid.square_tree()
    if not routes:  # (the plans run elsewhere: a planning process builds its own)
        return
    if cost_weight is None:
        cost_weight = DEFAULT_COST_WEIGHT if costs is not None else 0.0
    (x0, x1), (y0, y1) = grid.bounds if bounds is None else bounds
    slack = PLANNING_SLACK_CELLS * grid.resolution
    prepare_routes(grid, float(margin) + slack, costs if cost_weight > 0 else None,
                   float(cost_weight))


def evaluate(
    scene: Scene,
    middle_points,
    num_interpolation_points: int = 100,
    penalty: float = 100.0,
    margin: float = 0.0,
    objective: str = "certified",
) -> PlanResult:
    """Evaluate given middle points ``(N, 2)`` without optimising (same fields as :func:`plan`)."""
    t0 = time.perf_counter()
    mid = points_array("middle_points", middle_points)
    cost = PathCost(scene, len(mid), num_interpolation_points, penalty=penalty, margin=margin,
                    objective=objective)
    return build_result(scene, cost, mid.ravel(), history=np.zeros(0), evaluations=1,
                        iterations=0, wall_time=time.perf_counter() - t0, seed=None,
                        algorithm="none")
