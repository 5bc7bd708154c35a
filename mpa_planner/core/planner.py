"""
``plan()`` and ``evaluate()``: the public entry points of the core.

``plan`` builds the cost of a scene (:class:`~mpa_planner.core.objective.PathCost`),
runs an optimiser (MPA or PSO) over the middle points and returns a
:class:`PlanResult` whose clearance is certified on the continuous spline.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from .costfield import NAV2_INFLATION, CostField
from .geometry import (cubic_at, piece_coefficients, polyline_clearance, spline_clearance,
                       spline_extent)
from .objective import OBJECTIVES, PathCost
from .observer import Offset, PlanObserver, tell_measure
from .optimizers import OPTIMIZERS
from .optimizers.common import initial_population, make_rng
from .refine import refine_population
from .route import Route, disconnected_on_cells, find_route, prepare_routes
from .seeding import (
    FLANK_CELLS,
    MAX_MIDDLE_POINTS,
    SAMPLES_PER_PIECE,
    chord_parameters,
    clearance_estimate,
    cost_route_points,
    grid_route_points,
    middle_points_for,
    route_guess,
    seed_points,
)
from .scene import InvalidValueError, Scene, points_array
from .windows import WINDOWED_ABOVE, Pinned, Sweep, WholeCurve, whole_spline, windows_for

__all__ = ["plan", "plan_through", "evaluate", "prepare", "PlanResult", "PlanStatus", "PRESETS",
           "ALGORITHMS"]

ALGORITHMS = tuple(OPTIMIZERS)

#: Named settings. ``"paper"`` is exactly the paper's MPA configuration
#: (simulation 1: 25 agents x 500 iterations, N = 4, M = 100, rho = 100) with
#: nothing added (no planning slack, no best-certified-agent fallback: ``safeguards``);
#: ``"default"`` is what :func:`plan` uses unless told otherwise
#: (``None``: N from the route's turns, M from N).
PRESETS: dict[str, dict] = {
    "paper": dict(
        algorithm="mpa",
        num_agents=25,
        max_iterations=500,
        num_middle_points=4,
        num_interpolation_points=100,
        penalty=100.0,
        options=dict(variant="original", num_populations=1, init="uniform"),
        refine=0,
        route_seed=False,
        safeguards=False,
    ),
    "default": dict(
        algorithm="mpa",
        num_agents=20,
        max_iterations=150,
        num_middle_points=None,
        num_interpolation_points=None,
        penalty=100.0,
        options=dict(variant="original", num_populations=2, init="lhs"),
        refine=100,
        route_seed=True,
        safeguards=True,
    ),
}

#: the certified objective plans with the margin grown by this fraction of the bounds' diagonal
PLANNING_SLACK = 1e-4
#: ... and on a map by at least this fraction of a cell
PLANNING_SLACK_CELLS = 0.02

#: on a grid route M follows the route's length (see _sample_spacing), at least
#: MIN_SAMPLES_PER_PIECE a piece; a sample's test asks for sqrt(m^2 + l^2) instead of m, which
#: costs SAMPLE_SLACK of a cell (or of the margin, if larger) where the path passes a corner
SAMPLE_SLACK = 0.02
MIN_SAMPLES_PER_PIECE = 4
MIN_GRID_SAMPLES = 50

#: below this margin (cells) the samples are spaced as at this one: at margin 0 (a Nav2 costmap,
#: whose inflation holds the robot) a path then passes a cell's corner a hair (~0.14 cell) wider,
#: with a third of the samples
MIN_BEND_CELLS = 0.5
#: at least this many samples (the paper's M) when M is chosen automatically
MIN_SAMPLES = 100
#: the samples of a grid route are between these many cells apart
MIN_SPACING_CELLS = 0.1
MAX_SPACING_CELLS = 2.0
#: path_spacing: the arc length is measured on this many samples per spline piece; a spacing
#: whose chords cut a corner of the margin is halved up to this many times
SPACING_FINE = 64
SPACING_HALVINGS = 3
#: initial step of the final refinement, as a fraction of the bounds
REFINE_SIGMA = 0.002

#: on a grid route the final refinement runs at least this many iterations per turn of the route
#: (each iteration moves a run of a few middle points)
GRID_REFINE_PER_TURN = 20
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

#: on a grid route (the default preset) the optimiser and the refinement end once the best cost
#: has improved by at most GRID_STALL_TOL of itself in GRID_STALL_ITERATIONS iterations: the
#: route's seed is within a fraction of a percent of the result there (measured on Nav2
#: costmaps: 0.003-0.15 %), and the rest of the budget bought nothing
GRID_STALL_ITERATIONS = 8
GRID_STALL_TOL = 1e-4
#: ... and the seed's brief refinement ends at a gain of at most this (the final one polishes)
SEED_STALL_TOL = 1e-3

#: the cost term's weight when the scene has costs (a Nav2 costmap's) and none is given: a metre
#: along an inscribed edge costs this many metres more (see costfield.py)
DEFAULT_COST_WEIGHT = 1.2

#: a windowed plan's middle points at most (a sanity cap: windows keep the work linear in them)
MAX_WINDOWED_POINTS = 20_000
#: refinement iterations a window at least
WINDOW_REFINE = 40
#: a time-limited plan starts another attempt (GRID_ATTEMPTS) only with this fraction of its
#: limit left (its route is kept, but its seed, windows and certificate take time)
ATTEMPT_TIME_LEFT = 0.1
#: a time-limited sweep gives each window a share of the time left (see _WindowShares), this
#: fraction of it to the optimiser and the rest to the refinement (which mends most)
WINDOW_MPA_SHARE = 0.25
#: time_limit: the optimiser stops this long (s), and this much a sample of M, before the limit,
#: for the certificate and the published path
CERTIFY_SECONDS = 0.02
CERTIFY_SECONDS_PER_SAMPLE = 6e-5

#: spread of the seeded population around the route guess, as a fraction of the bounds
SEED_NOISE = 0.01
#: ... on a grid route (a map, or many circles), where a curve through many points in narrow
#: passages only survives small moves; there the one population is the seeded one (agents spread
#: over a whole map are never feasible and cost evaluations in every wall they cross)
GRID_SEED_NOISE = 0.001


class PlanStatus(str, enum.Enum):
    """How :func:`plan` ended (a ``str``: ``status == "ok"`` also works)."""

    OK = "ok"                       # the optimiser ran to the end (or nothing was left to plan)
    STOPPED = "stopped"             # the callback stopped it
    TIMEOUT = "timeout"             # time_limit passed before a certified path was found
    UNREACHABLE = "unreachable"     # no route exists at the margin: nothing was optimised

    def __str__(self) -> str:
        return self.value


@dataclass
class PlanResult:
    """
    Outcome of :func:`plan` or :func:`evaluate`.

    - ``length``: L, length of the M-point polyline (paper Eq. 8), m.
    - ``cost``, ``violation``: the objective's value and its V (see ``objective``).
    - ``min_clearance``: certified lower bound (within ``1e-9``) of the distance
      from the continuous spline to the nearest obstacle edge; ``inf`` without obstacles.
    - ``feasible``: ``min_clearance >= margin``, the whole curve inside the bounds
      (``inside_bounds``, exact) and the cost finite.
    - ``middle_points`` ``(N, 2)``; ``path`` ``(K, 2)`` dense samples of the spline
      (start first, goal last) whose polyline also keeps the margin when feasible;
      ``path_clearance``: exact clearance of that polyline.
    - ``history`` ``(T,)``: best cost after each iteration.
    - ``status``: ``"ok"`` (the optimiser ran to the end; ``success`` when also feasible),
      ``"stopped"`` (by the callback), ``"unreachable"`` (no route exists at the margin:
      nothing was optimised, ``message`` says why); ``message``: what happened.
    """

    length: float
    cost: float
    violation: float
    feasible: bool
    min_clearance: float
    middle_points: np.ndarray
    path: np.ndarray
    path_clearance: float
    inside_bounds: bool
    history: np.ndarray
    evaluations: int
    iterations: int
    wall_time: float
    seed: int | None
    algorithm: str
    objective: str
    margin: float
    status: PlanStatus = PlanStatus.OK
    message: str = ""
    settings: dict = field(default_factory=dict)
    #: ``(N + 2,)`` the spline's knot parameters (start 0, goal 1): with start, the middle
    #: points and goal they give the curve (a not-a-knot cubic spline) again
    knots_t: np.ndarray | None = None
    #: m, ``integral of f ds`` along ``path`` of the scene's costs (costfield.py); 0 without
    traversal_cost: float = 0.0

    @property
    def success(self) -> bool:
        """Return True only for a finished plan whose path is certified collision-free."""
        return self.feasible and self.status == PlanStatus.OK


def _build_result(scene, cost: PathCost, x, **kw) -> PlanResult:
    """Return the PlanResult of middle points ``x`` ``(2N,)`` measured by ``cost``."""
    terms = cost.terms(np.asarray(x, float)[None, :])
    coef = piece_coefficients(cost.basis, cost.knot_vector(x))
    return _curve_result(
        scene, coef, cost.basis.knots_t, cost.samples(np.asarray(x, float)[None, :])[0], x,
        length=float(terms.length[0]), cost=float(terms.cost[0]),
        violation=float(terms.violation[0]), objective=cost.objective,
        margin=cost.margin if kw.get("margin") is None else kw.pop("margin"), **kw)


def _curve_result(
    scene,
    coef,
    knots_t,
    samples,
    x,
    *,
    length,
    cost,
    violation,
    objective,
    margin,
    history,
    evaluations,
    iterations,
    wall_time,
    seed,
    algorithm,
    status=PlanStatus.OK,
    message="",
    settings=None,
    path_density=2,
    path_spacing=None,
) -> PlanResult:
    """
    Return the PlanResult of the spline (piece coefficients ``coef`` ``(4, P)``, ``knots_t``).

    ``samples`` ``(M,)`` complex: its M samples (the certified polyline); the clearance is
    certified here on the continuous curve, and the published path checked exactly.
    """
    obs, sq = scene.obstacle_array, scene.square_array
    clr = spline_clearance(coef, knots_t, obs, squares=sq, grid=scene.grid)
    (ex0, ex1), (ey0, ey1) = spline_extent(coef, knots_t)
    (bx0, bx1), (by0, by1) = scene.bounds
    tol = 1e-9 * max(1.0, abs(bx0), abs(bx1), abs(by0), abs(by1))
    in_bounds = ex0 >= bx0 - tol and ex1 <= bx1 + tol and ey0 >= by0 - tol and ey1 <= by1 + tol
    finite = bool(np.isfinite(cost))
    feasible = finite and clr.lower >= margin and in_bounds
    # Dense path: the M samples refined path_density times; its polyline is
    # checked exactly and, if it cut a corner, the certified M-point one is used.
    m = len(samples)
    t = np.linspace(0.0, 1.0, (m - 1) * path_density + 1)
    dense = _evaluate(coef, knots_t, t)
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
    return PlanResult(
        length=float(length),
        cost=float(cost),
        violation=float(violation),
        feasible=bool(feasible),
        min_clearance=float(clr.lower),
        middle_points=np.asarray(x, float).reshape(-1, 2).copy(),
        path=path,
        path_clearance=float(path_clr),
        inside_bounds=bool(in_bounds),
        history=np.asarray(history, float),
        evaluations=int(evaluations),
        iterations=int(iterations),
        wall_time=float(wall_time),
        seed=seed,
        algorithm=algorithm,
        objective=objective,
        margin=float(margin),
        status=status,
        message=message,
        settings=dict(settings or {}),
        knots_t=np.array(knots_t, float),
        traversal_cost=scene.costs.integral(path) if scene.costs is not None else 0.0,
    )


def _evaluate(coef: np.ndarray, knots_t: np.ndarray, t: np.ndarray) -> np.ndarray:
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
    fine = _evaluate(coef, knots_t, fine_t)
    arc = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(fine)))])
    best = None
    for k in range(SPACING_HALVINGS + 1):
        n = max(2, int(np.ceil(arc[-1] / (spacing / 2**k))) + 1)
        t = np.interp(np.linspace(0.0, arc[-1], n), arc, fine_t)
        t[0], t[-1] = 0.0, 1.0
        pts = _evaluate(coef, knots_t, t)
        clr, _ = polyline_clearance(pts, obs, squares=squares, grid=grid)
        if best is None or clr > best[1]:
            best = (pts, float(clr))
        if clr >= margin:
            break
    return best


class _Clock(PlanObserver):
    """
    The callback of a plan with a ``time_limit``: stops it in time to certify and answer.

    Wraps the caller's ``callback`` (None: none); :attr:`timed_out` tells a stop by time from
    one by the caller. It stops the optimiser :attr:`reserve` s before the limit: the time the
    final certificate and the published path take (CERTIFY_SECONDS + CERTIFY_SECONDS_PER_SAMPLE
    a sample, at most half the limit), set by :meth:`reserve_for` once M is known.
    """

    def __init__(self, limit: float, callback):
        self.limit, self.callback = limit, callback
        self.start = time.perf_counter()
        self.reserve = min(0.5 * limit, CERTIFY_SECONDS)
        self.timed_out = False
        self.offset = 0  # iterations of earlier attempts or legs, added to the caller's count

    def measured_by(self, cost) -> None:
        tell_measure(self.callback, cost)

    def reserve_for(self, num_samples: int) -> None:
        self.reserve = min(0.5 * self.limit,
                           CERTIFY_SECONDS + CERTIFY_SECONDS_PER_SAMPLE * num_samples)

    def left(self) -> float:
        """Return the time (s) left before the optimiser must stop (negative: past it)."""
        return self.limit - self.reserve - (time.perf_counter() - self.start)

    def expired(self) -> bool:
        if self.left() < 0:
            self.timed_out = True
        return self.timed_out

    def __call__(self, it, best_cost, best_x) -> bool:
        if self.callback is not None and self.callback(self.offset + it, best_cost, best_x):
            return True
        return self.expired()


def _scalar_options(used: dict) -> dict:
    """Return the optimiser options for ``settings``: scalars as they are, arrays as "array"."""
    return {k: (v if isinstance(v, (str, int, float)) else "array") for k, v in used.items()}


def _finished(out: PlanResult, callback) -> PlanResult:
    """
    Return ``out`` with the message of a run that certified no path, and its time-limit status.

    A plan stopped by its time limit is OK with its path if certified, else TIMEOUT.
    """
    if out.status == PlanStatus.OK and out.feasible and out.message:
        out.message = f"a certified collision-free path (the optimiser: {out.message})"
    if out.status == PlanStatus.OK and not out.feasible:
        out.message = (
            f"the optimiser found no certified collision-free path (best: min clearance "
            f"{out.min_clearance:.4g} m, margin {out.margin:.4g} m)"
        )
    timed_out = isinstance(callback, _Clock) and callback.timed_out
    if timed_out and out.status != PlanStatus.UNREACHABLE:
        if out.feasible:
            out.status = PlanStatus.OK
            out.message = (f"time_limit {callback.limit:g} s reached: the best certified path "
                           "found by then")
        else:
            out.status = PlanStatus.TIMEOUT
            out.message = f"no certified path within time_limit {callback.limit:g} s"
    return out


def _seeded(seed):
    """Return :func:`make_rng` of ``seed``; a bad one is an InvalidValueError naming ``seed``."""
    try:
        return make_rng(seed)
    except ValueError:
        raise InvalidValueError(
            "seed", seed, "must be a non-negative integer, a numpy Generator or None") from None


def _check_int(name, value, low):
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or value < low
    ):
        raise InvalidValueError(name, value, f"must be an integer >= {low}")
    return int(value)


def _check_positive(name, value, unit):
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
        or value <= 0
    ):
        raise InvalidValueError(name, value, f"must be a finite number > 0 {unit}")
    return float(value)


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

    ``cost_weight`` (>= 0): the path's cost adds ``cost_weight * integral of f ds``, ``f`` the
    ground's normalised cost (:mod:`~mpa_planner.core.costfield`): ``scene.costs`` (a Nav2
    costmap's), or without them Nav2's inflation formula on the scene's exact distance field
    (``inflation_radius`` m, ``cost_scaling_factor`` 1/m, NAV2_INFLATION by default, the margin as
    the inscribed radius). None: DEFAULT_COST_WEIGHT when the scene has costs (and the preset
    is not ``"paper"``), else 0 (the shortest certified path). The cost shapes the path only: a
    cost-aware plan that cannot be certified is planned again without it.
    """
    if time_limit is not None:  # one clock for every attempt and window of this plan
        callback = _Clock(_check_positive("time_limit", time_limit, "s"), callback)
    if not isinstance(scene, Scene):
        raise InvalidValueError("scene", type(scene).__name__, "must be a Scene")
    scene, cost_weight = _with_costs(scene, preset, objective, margin, cost_weight,
                                     inflation_radius, cost_scaling_factor)
    kw = dict(algorithm=algorithm, preset=preset, seed=seed, num_agents=num_agents,
              max_iterations=max_iterations, num_middle_points=num_middle_points,
              num_interpolation_points=num_interpolation_points, penalty=penalty, margin=margin,
              objective=objective, refine=refine, route_seed=route_seed,
              path_spacing=path_spacing, flank_cells=flank_cells, **options)
    out = _plan_attempts(scene, callback, cost_weight, kw)
    if cost_weight > 0 and out.status == PlanStatus.OK and not out.feasible:
        # cost never buys unsafety: the shortest-path plan, certified or not, answers then
        first = out
        out = _plan_attempts(scene, callback, 0.0, kw)
        out.evaluations += first.evaluations
        out.wall_time += first.wall_time
        out.message = (f"the cost-aware plan was not certified ({first.message}); planned "
                       f"without the cost: {out.message}")
        out.settings["cost_weight"] = 0.0
    return out


def _with_costs(scene, preset, objective, margin, cost_weight, inflation_radius,
                cost_scaling_factor):
    """Return ``(scene, weight)``: the weight asked for (or the default) and the costs it uses."""
    if cost_weight is None:
        cost_weight = (DEFAULT_COST_WEIGHT if scene.costs is not None and preset != "paper"
                       and objective == "certified" else 0.0)
    cost_weight = float(cost_weight)
    if not np.isfinite(cost_weight) or cost_weight < 0:
        raise InvalidValueError("cost_weight", cost_weight, "must be finite and >= 0")
    if cost_weight > 0 and scene.costs is None:
        r, k = NAV2_INFLATION
        costs = CostField.from_distance(
            scene, float(margin), r if inflation_radius is None else float(inflation_radius),
            k if cost_scaling_factor is None else float(cost_scaling_factor))
        scene = scene.with_costs(costs)
    return scene, cost_weight


def _plan_attempts(scene, callback, cost_weight, kw) -> PlanResult:
    """Plan once, or on a map with the default settings in the attempts of GRID_ATTEMPTS."""
    quick = (
        scene.grid is not None and kw["preset"] == "default"
        and kw["objective"] == "certified" and kw["algorithm"] in (None, "mpa")
        and kw["num_agents"] is None and kw["max_iterations"] is None
        and kw["num_middle_points"] is None and kw["route_seed"] in (None, True)
        and kw["flank_cells"] is None
    )
    kw = dict(kw, cost_weight=cost_weight)
    if quick:
        for name in ("num_agents", "max_iterations", "num_middle_points", "flank_cells"):
            kw.pop(name)
        return _quick_then_full(scene, kw.pop("seed"), callback, kw)
    return _plan_once(scene, callback=callback, **kw)


def _plan_once(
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
    cost_weight: float = 0.0,
    callback=None,
    automatic_budget: bool = False,
    routes: dict | None = None,
    **options,
) -> PlanResult:
    """
    One plan of :func:`plan` with its settings (``scene`` checked, ``cost_weight`` resolved).

    ``automatic_budget``: the agents and iterations are the planner's own (not the caller's), so
    on a grid route the runs end once they stall (GRID_STALL_ITERATIONS). ``routes``: routes
    found by earlier attempts on this scene, by (margin, cost weight), kept and reused.
    """
    t0 = time.perf_counter()
    if preset not in PRESETS:
        raise InvalidValueError("preset", preset, f"must be one of {tuple(PRESETS)}")
    p = PRESETS[preset]
    budget_given = num_agents is not None or max_iterations is not None
    algorithm = p["algorithm"] if algorithm is None else algorithm
    if algorithm not in ALGORITHMS:
        raise InvalidValueError("algorithm", algorithm, f"must be one of {ALGORITHMS}")
    if objective not in OBJECTIVES:
        raise InvalidValueError("objective", objective, f"must be one of {OBJECTIVES}")
    num_agents = _check_int("num_agents", p["num_agents"] if num_agents is None else num_agents, 2)
    max_iterations = _check_int(
        "max_iterations", p["max_iterations"] if max_iterations is None else max_iterations, 1
    )
    n_mid = p["num_middle_points"] if num_middle_points is None else num_middle_points
    n_mid = None if n_mid is None else _check_int("num_middle_points", n_mid, 1)
    n_int = (
        p["num_interpolation_points"]
        if num_interpolation_points is None
        else num_interpolation_points
    )
    n_int = None if n_int is None else _check_int("num_interpolation_points", n_int, 2)
    if path_spacing is not None:
        path_spacing = _check_positive("path_spacing", path_spacing, "m")
    if flank_cells is None:
        flank_cells = FLANK_CELLS
    flank_cells = _check_positive("flank_cells", flank_cells, "cells")
    refine_given = refine
    refine = _check_int("refine", p["refine"] if refine is None else refine, 0)
    penalty = p["penalty"] if penalty is None else penalty
    allowed = OPTIMIZERS[algorithm].options
    unknown = set(options) - allowed
    if unknown:
        raise InvalidValueError(
            "options", sorted(unknown), f"not options of {algorithm}: {sorted(allowed)}"
        )
    opts = {k: v for k, v in p["options"].items() if k in allowed}
    if algorithm != p["algorithm"]:
        opts = {k: v for k, v in opts.items() if k == "init"}
    opts.update(options)
    scene.check_clear(margin)
    rng, seed_used = _seeded(seed)
    if np.array_equal(scene.start, scene.goal):
        return _at_goal(scene, margin, objective, algorithm, seed_used, t0)
    route_seed = bool(p["route_seed"] if route_seed is None else route_seed)
    # certified: plan a hair wider than asked, so that the optimum of the penalty (which sits
    # on the boundary, often a hair inside it) still keeps the margin asked for; the route is
    # found at that margin (its points are seeds) unless only the margin asked for lets it through
    # a new map: whether the free cells join start and goal at all, before its distance field
    cut = (disconnected_on_cells(scene)
           if scene.grid is not None and not scene.grid.has_lattice else None)
    if cut is not None:
        return _unreachable(scene, cut, margin, objective, algorithm, seed_used, t0)
    safeguards = p["safeguards"] and objective == "certified"
    slack = _planning_slack(scene, margin) if safeguards else 0.0
    route = None

    def route_at(m):
        key = (m, cost_weight)
        if routes is not None and key in routes:
            return routes[key]
        found = find_route(scene, m, cost_weight)
        if routes is not None:
            routes[key] = found
        return found
    if route_seed or n_mid is None or scene.grid is not None:
        route = route_at(margin + slack)
        if not route.found and slack > 0:
            slack = 0.0
            route = route_at(margin)
    if route is not None and not route.found:
        return _unreachable(scene, route, margin, objective, algorithm, seed_used, t0)
    plan_margin = margin + slack
    grid_points = None
    if n_mid is None:
        on_grid = route is not None and route.on_grid and route_seed
        if on_grid and cost_weight > 0:
            grid_points = cost_route_points(route, flank_cells / FLANK_CELLS,
                                            max_points=MAX_WINDOWED_POINTS)
            n_mid = len(grid_points) // 2
        elif on_grid and scene.grid is not None:
            grid_points = grid_route_points(scene, route, plan_margin, flank_cells,
                                            max_points=MAX_WINDOWED_POINTS)
            n_mid = len(grid_points) // 2
        else:
            n_mid = middle_points_for(route) if route is not None else 4
    if n_int is None:
        if grid_points is not None:  # a grid route: by its length
            circles = scene.obstacle_array
            bend = margin + (
                float(circles[:, 2].min()) if scene.grid is None and len(circles) else 0.0
            )
            spacing = _sample_spacing(bend, route.resolution)
            n_int = max(
                MIN_GRID_SAMPLES,
                MIN_SAMPLES_PER_PIECE * (n_mid + 1) + 1,
                int(np.ceil(route.length / spacing)) + 1,
            )
        else:
            n_int = max(MIN_SAMPLES, SAMPLES_PER_PIECE * (n_mid + 1) + 1)
    windowed = grid_points is not None and n_mid > WINDOWED_ABOVE and objective == "certified"
    if not windowed and grid_points is not None and n_mid > MAX_MIDDLE_POINTS:
        grid_points = (cost_route_points(route, flank_cells / FLANK_CELLS) if cost_weight > 0
                       else grid_route_points(scene, route, plan_margin, flank_cells))
        n_mid = len(grid_points) // 2
    if grid_points is not None and refine_given is None:  # a winding grid route: more to mend
        refine = max(refine, GRID_REFINE_PER_TURN * (len(route.corners) - 2)) if refine else 0
    knots_t, starts = None, None
    if windowed:
        if OPTIMIZERS[algorithm].populations and "num_populations" not in options:
            opts["num_populations"] = 1  # see GRID_SEED_NOISE
        return _plan_windows(
            scene, grid_points, n_int, route, penalty=penalty, plan_margin=plan_margin,
            margin=margin, algorithm=algorithm, opts=opts, agents=num_agents,
            iterations=max_iterations, rng=rng, refine=refine, callback=callback,
            safeguards=safeguards, path_spacing=path_spacing, t0=t0, seed=seed_used,
            refine_floor=refine_given is None, cost_weight=cost_weight,
            stall=_stall(p, route, route_seed) if automatic_budget else None,
            settings=dict(preset=preset, attempts=1, num_agents=num_agents,
                          max_iterations=max_iterations, num_middle_points=n_mid,
                          num_interpolation_points=n_int, penalty=float(penalty),
                          route_seed=route_seed, route=route.method.value, flank_cells=flank_cells,
                          cost_weight=cost_weight))
    if route_seed:
        starts = (
            [grid_points]
            if grid_points is not None
            else seed_points(scene, route, n_mid, plan_margin)
        )
        if route.on_grid:  # legs and turns: chord-length knots
            knots_t = chord_parameters(scene, starts[-1])
    cost = PathCost(
        scene,
        n_mid,
        n_int,
        penalty=penalty,
        margin=plan_margin,
        objective=objective,
        knots_t=knots_t,
        costs=scene.costs,
        cost_weight=cost_weight,
    )
    stall = _stall(p, route, route_seed) if automatic_budget else None
    if stall is None and route_seed and not budget_given and _straight(route, cost_weight) \
            and p["safeguards"]:
        stall = GRID_STALL_ITERATIONS  # the seed is the exact optimum: the runs end once stalled
    guess = (route_guess(cost, starts, rng, stall_iterations=stall, stall_tol=SEED_STALL_TOL)
             if route_seed else None)
    if route_seed and route.on_grid and OPTIMIZERS[algorithm].populations:
        if "num_populations" not in options:
            opts["num_populations"] = 1  # see GRID_SEED_NOISE
    tell_measure(callback, cost)
    if isinstance(callback, _Clock):
        callback.reserve_for(n_int)
    x, history, nfev, status, message, used = _optimise(
        cost, algorithm, opts, num_agents, max_iterations, rng, guess, route, refine, callback,
        stall=stall,
    )
    # a penalty method ends on the boundary, often a hair inside it: the shortest agent that was
    # certified clear (V == 0) on the way wins then
    if safeguards and cost.best_feasible is not None:
        fx = cost.terms(np.asarray(x, float)[None, :])
        if not (fx.violation[0] == 0.0 and np.isfinite(fx.cost[0])):
            x = cost.best_feasible
    settings = dict(
        preset=preset,
        attempts=1,
        num_agents=num_agents,
        max_iterations=max_iterations,
        num_middle_points=n_mid,
        num_interpolation_points=n_int,
        penalty=float(penalty),
        refine=refine,
        route_seed=route_seed,
        route=route.method.value if route else "none",
        flank_cells=flank_cells,
        cost_weight=cost_weight,
        **_scalar_options(used),
    )
    out = _build_result(
        scene,
        cost,
        x,
        history=history,
        evaluations=nfev,
        iterations=len(history),
        wall_time=time.perf_counter() - t0,
        seed=seed_used,
        algorithm=algorithm,
        status=status,
        message=message if status == PlanStatus.OK else "stopped by callback",
        settings=settings,
        path_spacing=path_spacing,
        margin=margin,
    )
    return _finished(out, callback)


def _quick_then_full(scene, seed, callback, kw) -> PlanResult:
    """
    Plan with each attempt of GRID_ATTEMPTS in turn, from the same seed, until one certifies.

    ``kw``: the other arguments of :func:`plan`. The result of a later attempt counts the work of
    all (evaluations, iterations, history, wall time).
    """
    t0 = time.perf_counter()
    if isinstance(seed, np.random.Generator):
        seed = int(seed.integers(0, 2**62))
    else:
        seed = _seeded(seed)[1]  # (validated) the same seed for every attempt
    full = PRESETS[kw["preset"]]
    done, evaluations, history, routes = 0, 0, [], {}
    base = callback.offset if isinstance(callback, _Clock) else 0  # (a leg's, in plan_through)
    for k, (agents, iterations, flank) in enumerate(GRID_ATTEMPTS):
        later = Offset(callback, done)  # iterations follow the earlier attempts'
        if isinstance(callback, _Clock):  # one clock for all attempts
            callback.offset, later = base + done, callback
        out = _plan_once(
            scene, seed=seed,
            num_agents=full["num_agents"] if agents is None else agents,
            max_iterations=full["max_iterations"] if iterations is None else iterations,
            flank_cells=flank, callback=None if callback is None else later,
            automatic_budget=True, routes=routes, **kw)
        evaluations += out.evaluations
        history.append(out.history)
        done += out.iterations
        if out.success or out.status != PlanStatus.OK:
            break
        if isinstance(callback, _Clock) and callback.left() < ATTEMPT_TIME_LEFT * callback.limit:
            callback.timed_out = True  # no time for another attempt:
            out = _finished(out, callback)  # TIMEOUT, nothing certified by then
            break
    out.evaluations = evaluations
    out.history = np.concatenate(history)
    out.iterations = len(out.history)
    out.wall_time = time.perf_counter() - t0
    out.settings["attempts"] = k + 1
    return out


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
    rng, seed_used = _seeded(kwargs.pop("seed", None))
    limit = kwargs.pop("time_limit", None)
    if limit is not None:  # one clock for all legs
        callback = _Clock(_check_positive("time_limit", limit, "s"), callback)
    done_iterations = 0
    leg_callback = callback if isinstance(callback, _Clock) else Offset(callback)
    results = []
    for i, sc in enumerate(legs):
        leg_callback.offset = done_iterations  # iterations follow the earlier legs'
        res = plan(sc, seed=int(rng.integers(0, 2**62)),
                   callback=None if callback is None else leg_callback, **kwargs)
        results.append(res)
        done_iterations += res.iterations
        if not res.success:
            break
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


def _plan_windows(scene, x0, n_int, route, *, penalty, plan_margin, margin, algorithm, opts,
                  agents, iterations, rng, refine, callback, safeguards, path_spacing, t0, seed,
                  settings, refine_floor=True, cost_weight=0.0, stall=None) -> PlanResult:
    """
    Plan a long grid route window by window (:mod:`~mpa_planner.core.windows`), from ``x0``.

    Every window runs the optimiser (``agents`` x ``iterations``) and its share of the
    refinement (``refine`` in all; with ``refine_floor`` at least WINDOW_REFINE a window) on its
    own sub-problem, seeded at the current points (``stall``: see :func:`_optimise`); then the
    whole spline is certified.
    """
    sweep = Sweep(scene, x0, chord_parameters(scene, x0), n_int)
    wins = windows_for(len(x0) // 2)
    floor = WINDOW_REFINE if refine_floor else 0
    refine_w = max(floor, int(np.ceil(refine / len(wins)))) if refine else 0
    history, nfev, status, message, violation, finite = [], 0, PlanStatus.OK, "", 0.0, True
    used = opts
    if isinstance(callback, _Clock):
        callback.reserve_for(n_int)
    tell_measure(callback, WholeCurve(scene, sweep.knots_t, n_int))  # what best_x means
    shares = _WindowShares(callback, len(wins)) if isinstance(callback, _Clock) else None
    for k, w in enumerate(wins):
        if isinstance(callback, _Clock) and callback.expired():  # the rest keep their seed
            status = PlanStatus.STOPPED
            break
        sc, sub_t, m_w, tangents, xw, fixed = sweep.problem(w, MIN_SAMPLES_PER_PIECE)
        cost = PathCost(sc, len(xw) // 2, m_w, penalty=penalty, margin=plan_margin,
                        knots_t=sub_t, end_tangents=tangents,
                        costs=scene.costs, cost_weight=cost_weight)
        sub = Pinned(cost, xw, fixed)

        def wcb(it, best_cost, best_x, done=sum(map(len, history)), w=w, sub=sub):
            whole = sweep.x.copy()  # the caller sees the whole curve's middle points
            whole[2 * w.lo:2 * (w.hi - 1)] = sub.full(best_x)
            return callback(done + it, best_cost, whole)
        mpa_cb, refine_cb = (None if callback is None else wcb), None
        if shares is not None:
            mpa_cb, refine_cb = shares.begin(k, wcb)
        xf, h, nf, status, msg, used = _optimise(
            sub, algorithm, opts, agents, iterations, rng, sub.free(xw), route, refine_w,
            mpa_cb, stall=stall, refine_callback=refine_cb)
        if shares is not None:
            status = PlanStatus.STOPPED if shares.stopped else PlanStatus.OK
            if shares.cut:
                msg = (f"time-limited: each of {len(wins)} windows had its share of the time "
                       f"left ({shares.cut} runs ended by it)")
        x = sub.full(xf)
        t = cost.terms(x[None, :])
        if safeguards and cost.best_feasible is not None and not (
            t.violation[0] == 0.0 and np.isfinite(t.cost[0])
        ):
            x = cost.best_feasible
            t = cost.terms(x[None, :])
        sweep.accept(w, x)
        violation += float(t.violation[0])
        finite &= bool(np.isfinite(t.cost[0]))
        history.append(h)
        nfev += nf
        message = msg
        if status != PlanStatus.OK:
            break
    spline = whole_spline(sweep.knots_t, sweep.knots)
    samples = spline(np.linspace(0.0, 1.0, n_int))
    length = float(np.abs(np.diff(samples)).sum())
    traversal = (scene.costs.integral(np.column_stack([samples.real, samples.imag]))
                 if cost_weight > 0 else 0.0)
    history = np.concatenate(history) if history else np.zeros(0)
    settings = dict(settings, windows=len(wins), refine=refine, **_scalar_options(used))
    out = _curve_result(
        scene, np.asarray(spline.c), sweep.knots_t, samples, sweep.x, length=length,
        cost=length * (1.0 + penalty * violation) + cost_weight * traversal if finite else np.inf,
        violation=violation,
        objective="certified", margin=margin, history=history, evaluations=nfev,
        iterations=len(history), wall_time=time.perf_counter() - t0, seed=seed,
        algorithm=algorithm, status=status,
        message=message if status == PlanStatus.OK else "stopped by callback",
        settings=settings, path_spacing=path_spacing)
    return _finished(out, callback)


class _WindowShares:
    """
    A time-limited sweep's shares of the time left, one a window, so that every window runs.

    Window ``k`` of ``count`` may use ``(deadline - now) / (count - k)`` s: WINDOW_MPA_SHARE of
    it for the optimiser, the rest for its refinement; a window that ends early leaves its time
    to the next. A window whose share is used is done (its best points kept) and the sweep goes
    on; only the plan's own clock or the caller's callback stop the sweep (:attr:`stopped`).
    """

    def __init__(self, clock: _Clock, count: int):
        self.clock, self.count, self.stopped = clock, count, False
        self.cut = 0  # windows whose share ended their optimiser or refinement

    def begin(self, k: int, callback):
        """Return window ``k``'s ``(optimiser, refinement)`` callbacks, each over ``callback``."""
        now = time.perf_counter()
        share = max(self.clock.left(), 0.0) / (self.count - k)
        mpa_end, end = now + WINDOW_MPA_SHARE * share, now + share

        def stop_at(t_end):
            def cb(it, best_cost, best_x):
                if callback(it, best_cost, best_x):
                    self.stopped = True
                    return True
                if time.perf_counter() > t_end:
                    self.cut += 1
                    return True
                return False
            return cb
        return stop_at(mpa_end), stop_at(end)


def _straight(route, cost_weight: float) -> bool:
    """Whether the route is the segment from start to goal and length alone is the objective."""
    return route is not None and route.found and len(route.path) == 2 and cost_weight == 0


def _stall(preset: dict, route, route_seed: bool) -> int | None:
    """GRID_STALL_ITERATIONS for a plan seeded by a grid route with the safeguards, else None."""
    on_grid = route is not None and route.on_grid and route_seed
    return GRID_STALL_ITERATIONS if on_grid and preset["safeguards"] else None


def _optimise(cost, algorithm, opts, agents, iterations, rng, guess, route, refine, callback,
              stall=None, refine_callback=None):
    """
    One run of the optimiser and the final refinement on ``cost``.

    The first population is seeded around ``guess`` (when given). ``stall``: iterations without
    progress (GRID_STALL_TOL) that end MPA and the refinement (None: they run their budget).
    ``refine_callback``: the refinement's own callback, which also runs after the optimiser's
    ``callback`` stopped it (a window's time share, see :class:`_WindowShares`); None: the
    refinement takes ``callback`` and runs only after a whole run.
    Returns ``(x, history, nfev, status, message, opts)``.
    """
    opts = dict(opts)
    if guess is not None:
        on_grid = route.on_grid
        pops = opts.get("num_populations", 1) if OPTIMIZERS[algorithm].populations else 1
        init = initial_population(
            opts.get("init", "uniform"), pops * agents, cost.lower, cost.upper, rng
        )
        spread = GRID_SEED_NOISE if on_grid else SEED_NOISE
        noise = rng.normal(0.0, spread, (agents - 1, cost.dim)) * (cost.upper - cost.lower)
        init[0] = guess
        init[1:agents] = np.clip(guess + noise, cost.lower, cost.upper)
        opts["init"] = init

    minimize = OPTIMIZERS[algorithm].minimize
    if OPTIMIZERS[algorithm].stalls and stall is not None:
        opts.update(stall_iterations=stall, stall_tol=GRID_STALL_TOL)
    res = minimize(cost, cost.lower, cost.upper, num_agents=agents, max_iterations=iterations,
                   seed=rng, callback=callback, **opts)
    x, history, nfev = res.x, res.history, res.nfev
    status = PlanStatus.STOPPED if res.status == 1 else PlanStatus.OK
    if refine and (status == PlanStatus.OK or refine_callback is not None):
        ref = refine_population(
            cost,
            res.get("population_best", res.x[None, :]),
            rng,
            iterations=refine,
            callback=callback if refine_callback is None else refine_callback,
            iteration_offset=res.nit,
            sigma0=REFINE_SIGMA,
            stall_iterations=stall,
            stall_tol=GRID_STALL_TOL,
        )
        if ref.fun < res.fun:
            x = ref.x
        history = np.concatenate([history, np.minimum(ref.history, res.fun)])
        nfev += ref.nfev
        if ref.status == 1:
            status = PlanStatus.STOPPED
    return x, history, nfev, status, res.message, opts


def _sample_spacing(bend: float, cell: float) -> float:
    """
    Return the spacing (m) of the samples along a grid route that bends round radius ``bend``.

    ``bend``: the margin on a map, margin + smallest radius among circles, at least
    MIN_BEND_CELLS; half chords l with ``sqrt(b^2 + l^2) <= b + SAMPLE_SLACK * max(cell, b)``,
    between 0.1 and 2 cells.
    """
    bend = max(bend, MIN_BEND_CELLS * cell)
    d = SAMPLE_SLACK * max(cell, bend)
    spacing = 2.0 * np.sqrt(2.0 * bend * d + d * d)
    return float(np.clip(spacing, MIN_SPACING_CELLS * cell, MAX_SPACING_CELLS * cell))


def _planning_slack(scene, margin: float) -> float:
    """
    How much wider than the margin the certified objective plans (m).

    ``PLANNING_SLACK`` of the bounds' diagonal, on a map at least ``PLANNING_SLACK_CELLS`` of a
    cell; at most half the room that start and goal have beyond the margin (the path must leave
    them).
    """
    slack = PLANNING_SLACK * float(np.hypot(*(scene.upper - scene.lower)))
    if scene.grid is not None:
        slack = max(slack, PLANNING_SLACK_CELLS * scene.grid.resolution)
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
    slack = max(PLANNING_SLACK * float(np.hypot(x1 - x0, y1 - y0)),
                PLANNING_SLACK_CELLS * grid.resolution)
    prepare_routes(grid, float(margin) + slack, costs if cost_weight > 0 else None,
                   float(cost_weight))


def _without_plan(margin, objective, algorithm, seed, t0, **fields) -> PlanResult:
    """Return a PlanResult of a request answered without optimising (``fields`` differ)."""
    return PlanResult(
        middle_points=np.zeros((0, 2)), history=np.zeros(0), evaluations=0, iterations=0,
        wall_time=time.perf_counter() - t0, seed=seed, algorithm=algorithm, objective=objective,
        margin=float(margin), **fields)


def _unreachable(scene, route: Route, margin, objective, algorithm, seed, t0) -> PlanResult:
    """Return the answer when no route exists: nothing optimised, ``status="unreachable"``."""
    return _without_plan(
        margin, objective, algorithm, seed, t0, length=np.inf, cost=np.inf, violation=np.inf,
        feasible=False, min_clearance=-np.inf, path=np.zeros((0, 2)), path_clearance=-np.inf,
        inside_bounds=False, status=PlanStatus.UNREACHABLE, message=route.message,
        settings=dict(route=route.method.value))


def _at_goal(scene, margin, objective, algorithm, seed, t0) -> PlanResult:
    """Return the answer when start and goal coincide: the two-pose path there."""
    path = np.array([scene.start, scene.goal], dtype=float)
    z = path[:, 0] + 1j * path[:, 1]
    clr, _ = polyline_clearance(
        z, scene.obstacle_array, squares=scene.square_array, grid=scene.grid
    )
    return _without_plan(
        margin, objective, algorithm, seed, t0, length=0.0, cost=0.0, violation=0.0,
        feasible=True, min_clearance=float(clr), path=path, path_clearance=float(clr),
        inside_bounds=True, status=PlanStatus.OK,
        message="start and goal coincide: nothing to plan", settings=dict(route="none"))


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
    cost = PathCost(
        scene,
        len(mid),
        num_interpolation_points,
        penalty=penalty,
        margin=margin,
        objective=objective,
    )
    return _build_result(
        scene,
        cost,
        mid.ravel(),
        history=np.zeros(0),
        evaluations=1,
        iterations=0,
        wall_time=time.perf_counter() - t0,
        seed=None,
        algorithm="none",
    )
