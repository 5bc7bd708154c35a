"""
What :func:`~mpa_planner.core.plan` returns: :class:`PlanResult` and :class:`PlanStatus`.

Also the answers made without optimising (start at the goal, no route) and the final word on a
plan's status and message (:func:`finished`).
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from .geometry import polyline_clearance

__all__ = ["PlanResult", "PlanStatus", "finished", "unreachable", "at_goal"]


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


def finished(out: PlanResult, clock=None) -> PlanResult:
    """
    Return ``out`` with the message of a run that certified no path, and its time-limit status.

    ``clock``: the plan's :class:`~mpa_planner.core.deadline.Deadline` (None: no time limit). A
    plan stopped by its time limit is OK with its path if certified, else TIMEOUT.
    """
    if out.status == PlanStatus.OK and out.feasible and out.message:
        out.message = f"a certified collision-free path (the optimiser: {out.message})"
    if out.status == PlanStatus.OK and not out.feasible:
        out.message = (
            f"the optimiser found no certified collision-free path (best: min clearance "
            f"{out.min_clearance:.4g} m, margin {out.margin:.4g} m)"
        )
    if clock is not None and clock.timed_out and out.status != PlanStatus.UNREACHABLE:
        if out.feasible:
            out.status = PlanStatus.OK
            out.message = (f"time_limit {clock.limit:g} s reached: the best certified path "
                           "found by then")
        else:
            out.status = PlanStatus.TIMEOUT
            out.message = f"no certified path within time_limit {clock.limit:g} s"
    return out


def _without_plan(margin, objective, algorithm, seed, t0, **fields) -> PlanResult:
    """Return a PlanResult of a request answered without optimising (``fields`` differ)."""
    return PlanResult(
        middle_points=np.zeros((0, 2)), history=np.zeros(0), evaluations=0, iterations=0,
        wall_time=time.perf_counter() - t0, seed=seed, algorithm=algorithm, objective=objective,
        margin=float(margin), **fields)


def unreachable(route, margin, objective, algorithm, seed, t0) -> PlanResult:
    """Return the answer when no ``route`` exists: nothing optimised, ``status="unreachable"``."""
    return _without_plan(
        margin, objective, algorithm, seed, t0, length=np.inf, cost=np.inf, violation=np.inf,
        feasible=False, min_clearance=-np.inf, path=np.zeros((0, 2)), path_clearance=-np.inf,
        inside_bounds=False, status=PlanStatus.UNREACHABLE, message=route.message,
        settings=dict(route=route.method.value))


def at_goal(scene, margin, objective, algorithm, seed, t0) -> PlanResult:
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
