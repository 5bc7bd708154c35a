"""``plan()`` and ``evaluate()``: the public entry points of the core.

``plan`` builds the cost of a scene (:class:`~mpa_planner.core.objective.PathCost`),
runs an optimiser (MPA or PSO) over the middle points and returns a
:class:`PlanResult` whose clearance is certified on the continuous spline.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .geometry import piece_coefficients, polyline_clearance, spline_clearance, spline_extent
from .objective import OBJECTIVES, PathCost
from .optimizers import minimize_mpa, minimize_pso
from .optimizers.common import initial_population, make_rng
from .refine import refine_population
from .seeding import route_guess
from .scene import InvalidValueError, Scene, points_array

__all__ = ["plan", "evaluate", "PlanResult", "PRESETS", "ALGORITHMS"]

ALGORITHMS = ("mpa", "pso")

#: Named settings. ``"paper"`` is exactly the paper's MPA configuration
#: (simulation 1: 25 agents x 500 iterations, N = 4, M = 100, rho = 100) with
#: nothing added; ``"default"`` is what :func:`plan` uses unless told otherwise.
PRESETS: dict[str, dict] = {
    "paper": dict(algorithm="mpa", num_agents=25, max_iterations=500, num_middle_points=4,
                  num_interpolation_points=100, penalty=100.0,
                  options=dict(variant="original", num_populations=1, init="uniform"),
                  refine=0, route_seed=False),
    "default": dict(algorithm="mpa", num_agents=20, max_iterations=150, num_middle_points=4,
                    num_interpolation_points=100, penalty=100.0,
                    options=dict(variant="original", num_populations=2, init="lhs"),
                    refine=100, route_seed=True),
}

_MPA_OPTIONS = {"fads", "p", "levy_beta", "levy_scale", "variant", "num_populations", "init"}
_PSO_OPTIONS = {"inertia", "inertia_damping", "c1", "c2", "alpha", "init"}


@dataclass
class PlanResult:
    """Outcome of :func:`plan` or :func:`evaluate`.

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
    status: str = "ok"
    message: str = ""
    settings: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """True only for a finished plan whose path is certified collision-free."""
        return self.feasible and self.status == "ok"


def _spline_knots(scene: Scene, middle: np.ndarray) -> np.ndarray:
    pts = np.vstack([scene.start, np.asarray(middle, float).reshape(-1, 2), scene.goal])
    return pts[:, 0] + 1j * pts[:, 1]


def _build_result(scene, cost: PathCost, x, *, history, evaluations, iterations, wall_time, seed,
                  algorithm, status="ok", message="", settings=None, path_density=2) -> PlanResult:
    terms = cost.terms(np.asarray(x, float)[None, :])
    basis = cost.basis
    knots = _spline_knots(scene, x)
    obs = scene.obstacle_array
    coef = piece_coefficients(basis, knots)
    clr = spline_clearance(coef, basis.knots_t, obs)
    (ex0, ex1), (ey0, ey1) = spline_extent(coef, basis.knots_t)
    (bx0, bx1), (by0, by1) = scene.bounds
    tol = 1e-9 * max(1.0, abs(bx0), abs(bx1), abs(by0), abs(by1))
    in_bounds = ex0 >= bx0 - tol and ex1 <= bx1 + tol and ey0 >= by0 - tol and ey1 <= by1 + tol
    finite = bool(np.isfinite(terms.cost[0]))
    feasible = finite and clr.lower >= cost.margin and in_bounds
    # Dense path: the M samples refined path_density times; its polyline is
    # checked exactly and, if it cut a corner, the certified M-point one is used.
    m = basis.num_samples
    t = np.linspace(0.0, 1.0, (m - 1) * path_density + 1)
    piece = np.clip(np.searchsorted(basis.knots_t, t, side="right") - 1, 0, basis.num_pieces - 1)
    u = t - basis.knots_t[piece]
    c3, c2, c1, c0 = coef[:, piece]                                   # the pieces, by Horner's rule
    dense = ((c3 * u + c2) * u + c1) * u + c0
    path_clr, _ = polyline_clearance(dense, obs)
    if feasible and path_clr < cost.margin:
        coarse = cost.samples(np.asarray(x, float)[None, :])[0]
        coarse_clr, _ = polyline_clearance(coarse, obs)
        if coarse_clr > path_clr:
            dense, path_clr = coarse, coarse_clr
    path = np.column_stack([dense.real, dense.imag])
    path[0], path[-1] = scene.start, scene.goal
    return PlanResult(
        length=float(terms.length[0]), cost=float(terms.cost[0]), violation=float(terms.violation[0]),
        feasible=bool(feasible), min_clearance=float(clr.lower),
        middle_points=np.asarray(x, float).reshape(-1, 2).copy(), path=path,
        path_clearance=float(path_clr), inside_bounds=bool(in_bounds), history=np.asarray(history, float), evaluations=int(evaluations),
        iterations=int(iterations), wall_time=float(wall_time), seed=seed, algorithm=algorithm,
        objective=cost.objective, margin=cost.margin, status=status, message=message,
        settings=dict(settings or {}))


def _check_int(name, value, low):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < low:
        raise InvalidValueError(name, value, f"must be an integer >= {low}")
    return int(value)


def plan(scene: Scene, algorithm: str | None = None, *, preset: str = "default", seed=None,
         num_agents: int | None = None, max_iterations: int | None = None,
         num_middle_points: int | None = None, num_interpolation_points: int | None = None,
         penalty: float | None = None, margin: float = 0.0, objective: str = "certified",
         refine: int | None = None, route_seed: bool | None = None, callback=None,
         **options) -> PlanResult:
    """Plan a path through ``scene``; explicit arguments override the ``preset``.

    ``algorithm``: ``"mpa"`` or ``"pso"``. ``objective``: ``"certified"`` (default:
    plans against the obstacles inflated by ``margin`` with a proof that the whole
    curve clears them) or ``"paper"`` (Eqs 7-13 as they are, samples only).
    ``refine``: iterations of the final vectorised local search (0: none).
    ``route_seed``: seed the first population around the exact shortest route
    (:mod:`~mpa_planner.core.seeding`); the other populations start spread out.
    ``callback(iteration, best_cost, best_x)`` after every iteration; returning
    true stops the run (the result then has ``status == "stopped"``).
    Extra keyword ``options`` go to the optimiser (MPA: ``fads``, ``p``,
    ``levy_beta``, ``levy_scale``, ``variant``, ``num_populations``, ``init``;
    PSO: ``inertia``, ``inertia_damping``, ``c1``, ``c2``, ``alpha``, ``init``).
    """
    t0 = time.perf_counter()
    if not isinstance(scene, Scene):
        raise InvalidValueError("scene", type(scene).__name__, "must be a Scene")
    if preset not in PRESETS:
        raise InvalidValueError("preset", preset, f"must be one of {tuple(PRESETS)}")
    p = PRESETS[preset]
    algorithm = p["algorithm"] if algorithm is None else algorithm
    if algorithm not in ALGORITHMS:
        raise InvalidValueError("algorithm", algorithm, f"must be one of {ALGORITHMS}")
    if objective not in OBJECTIVES:
        raise InvalidValueError("objective", objective, f"must be one of {OBJECTIVES}")
    num_agents = _check_int("num_agents", p["num_agents"] if num_agents is None else num_agents, 2)
    max_iterations = _check_int("max_iterations",
                                p["max_iterations"] if max_iterations is None else max_iterations, 1)
    n_mid = _check_int("num_middle_points",
                       p["num_middle_points"] if num_middle_points is None else num_middle_points, 1)
    n_int = _check_int("num_interpolation_points", p["num_interpolation_points"]
                       if num_interpolation_points is None else num_interpolation_points, 2)
    refine = _check_int("refine", p["refine"] if refine is None else refine, 0)
    penalty = p["penalty"] if penalty is None else penalty
    allowed = _MPA_OPTIONS if algorithm == "mpa" else _PSO_OPTIONS
    unknown = set(options) - allowed
    if unknown:
        raise InvalidValueError("options", sorted(unknown), f"not options of {algorithm}: {sorted(allowed)}")
    opts = {k: v for k, v in p["options"].items() if k in allowed}
    if algorithm != p["algorithm"]:
        opts = {k: v for k, v in opts.items() if k == "init"}
    opts.update(options)
    scene.check_clear(margin)
    cost = PathCost(scene, n_mid, n_int, penalty=penalty, margin=margin, objective=objective)
    rng, seed_used = make_rng(seed)
    route_seed = bool(p["route_seed"] if route_seed is None else route_seed)
    if route_seed:
        guess = route_guess(cost, rng)
        if guess is not None:
            pops = opts.get("num_populations", 1) if algorithm == "mpa" else 1
            init = initial_population(opts.get("init", "uniform"), pops * num_agents, cost.lower,
                                      cost.upper, rng)
            noise = rng.normal(0.0, 0.01, (num_agents - 1, cost.dim)) * (cost.upper - cost.lower)
            init[0] = guess
            init[1:num_agents] = np.clip(guess + noise, cost.lower, cost.upper)
            opts["init"] = init
    minimize = minimize_mpa if algorithm == "mpa" else minimize_pso
    res = minimize(cost, cost.lower, cost.upper, num_agents=num_agents, max_iterations=max_iterations,
                   seed=rng, callback=callback, **opts)
    x, history, nfev = res.x, res.history, res.nfev
    status = "stopped" if res.status == 1 else "ok"
    if refine and status == "ok":
        starts = res.get("population_best", res.x[None, :])
        ref = refine_population(cost, starts, rng, iterations=refine, callback=callback,
                                iteration_offset=res.nit, sigma0=0.002)
        if ref.fun < res.fun:
            x = ref.x
        history = np.concatenate([history, np.minimum(ref.history, res.fun)])
        nfev += ref.nfev
        if ref.status == 1:
            status = "stopped"
    settings = dict(preset=preset, num_agents=num_agents, max_iterations=max_iterations,
                    num_middle_points=n_mid, num_interpolation_points=n_int, penalty=float(penalty),
                    refine=refine, route_seed=route_seed,
                    **{k: (v if isinstance(v, (str, int, float)) else "array") for k, v in opts.items()})
    return _build_result(scene, cost, x, history=history, evaluations=nfev, iterations=len(history),
                         wall_time=time.perf_counter() - t0, seed=seed_used, algorithm=algorithm,
                         status=status, message=res.message if status == "ok" else "stopped by callback",
                         settings=settings)


def evaluate(scene: Scene, middle_points, num_interpolation_points: int = 100, penalty: float = 100.0,
             margin: float = 0.0, objective: str = "certified") -> PlanResult:
    """Evaluate given middle points ``(N, 2)`` without optimising (same fields as :func:`plan`)."""
    t0 = time.perf_counter()
    mid = points_array("middle_points", middle_points)
    cost = PathCost(scene, len(mid), num_interpolation_points, penalty=penalty, margin=margin,
                    objective=objective)
    return _build_result(scene, cost, mid.ravel(), history=np.zeros(0), evaluations=1, iterations=0,
                         wall_time=time.perf_counter() - t0, seed=None, algorithm="none")
