"""
Planning scene: start, goal, circular obstacles and rectangular bounds.

All lengths are in metres (or whatever unit the caller uses consistently).
An arbitrary obstacle is represented by its circumscribed circle, as in the
paper's Fig. 1; for a polygon that is its minimum enclosing circle, computed
exactly by :func:`minimum_enclosing_circle`.
"""

from __future__ import annotations

import copy

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .geometry import box_signed

__all__ = [
    "SceneError",
    "InvalidValueError",
    "OutsideBoundsError",
    "OccupiedError",
    "CircleObstacle",
    "Scene",
    "minimum_enclosing_circle",
    "points_array",
    "box_distance",
]


class SceneError(ValueError):
    """Invalid scene or planning input. ``field`` names the offending field."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}={value!r}: {reason}")

    def __reduce__(self):
        """Pickle as the same error (a plan in another process raises it here)."""
        return type(self), (self.field, self.value, self.reason)


class InvalidValueError(SceneError):
    """A number is not finite, a radius is not positive, bounds are empty, ..."""


class OutsideBoundsError(SceneError):
    """Start or goal lies outside the workspace bounds."""


class OccupiedError(SceneError):
    """Start or goal lies inside an obstacle (inflated by the margin)."""


def box_distance(z, squares: np.ndarray) -> np.ndarray:
    """
    Signed distance (negative inside) from points ``z`` (complex, broadcast) to squares ``(K, 3)``.

    Returns shape ``z.shape + (K,)``; squares are (cx, cy, half side), axis-aligned.
    """
    squares = np.asarray(squares, dtype=float).reshape(-1, 3)
    w = np.asarray(z)[..., None] - (squares[:, 0] + 1j * squares[:, 1])
    return box_signed(w, squares[:, 2])


def _finite_float(field: str, value) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(field, value, "is not a number") from None
    if not math.isfinite(f):
        raise InvalidValueError(field, value, "is not finite")
    return f


def _point(field: str, value) -> tuple[float, float]:
    try:
        items = list(value)
    except TypeError:
        raise InvalidValueError(field, value, "must be a pair (x, y)") from None
    if len(items) != 2:
        raise InvalidValueError(field, value, "must be a pair (x, y)")
    return (_finite_float(f"{field}.x", items[0]), _finite_float(f"{field}.y", items[1]))


@dataclass(frozen=True)
class CircleObstacle:
    """A circular obstacle: centre ``(x, y)`` and radius ``r`` > 0."""

    x: float
    y: float
    r: float

    def __post_init__(self):
        object.__setattr__(self, "x", _finite_float("obstacle.x", self.x))
        object.__setattr__(self, "y", _finite_float("obstacle.y", self.y))
        r = _finite_float("obstacle.r", self.r)
        if r <= 0.0:
            raise InvalidValueError("obstacle.r", self.r, "radius must be > 0")
        object.__setattr__(self, "r", r)

    @classmethod
    def from_polygon(cls, points) -> "CircleObstacle":
        """Return the circumscribed (minimum enclosing) circle of a polygon's vertices."""
        (cx, cy), r = minimum_enclosing_circle(points)
        if r <= 0.0:
            raise InvalidValueError("polygon", points, "all vertices coincide (zero area)")
        return cls(cx, cy, r)

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.r)


def _circle_two(a, b):
    c = (a + b) / 2.0
    return c, float(np.hypot(*(a - c)))


def _circle_three(a, b, c):
    """Circumcircle of three points, or None when they are collinear."""
    bx, by = b - a
    cx, cy = c - a
    d = 2.0 * (bx * cy - by * cx)
    if abs(d) < 1e-300:
        return None
    b2, c2 = bx * bx + by * by, cx * cx + cy * cy
    ux = (cy * b2 - by * c2) / d
    uy = (bx * c2 - cx * b2) / d
    centre = a + np.array([ux, uy])
    return centre, float(math.hypot(ux, uy))


def points_array(field: str, points) -> np.ndarray:
    """Return ``(n, 2)`` finite points (n >= 1); :class:`InvalidValueError` naming ``field``."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InvalidValueError(field, points, "must be a list of (x, y) points") from None
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 1:
        raise InvalidValueError(field, points, "must be a non-empty list of (x, y) points")
    if not np.all(np.isfinite(pts)):
        raise InvalidValueError(field, points, "has a non-finite coordinate")
    return pts


def minimum_enclosing_circle(points) -> tuple[tuple[float, float], float]:
    """
    Exact smallest circle containing all ``points`` (shape ``(n, 2)``).

    Welzl's incremental algorithm (deterministic order, O(n^3) worst case,
    fine for polygon vertex lists). Returns ``((cx, cy), r)``.
    """
    pts = points_array("polygon", points)
    # Relative tolerance for "inside" tests, so round-off never drops a point.
    scale = max(1.0, float(np.max(np.abs(pts))))
    eps = 1e-12 * scale

    def inside(circle, p):
        c, r = circle
        return math.hypot(*(p - c)) <= r + eps

    n = len(pts)
    circle = (pts[0].copy(), 0.0)
    for i in range(1, n):
        if inside(circle, pts[i]):
            continue
        circle = (pts[i].copy(), 0.0)
        for j in range(i):
            if inside(circle, pts[j]):
                continue
            circle = _circle_two(pts[i], pts[j])
            for k in range(j):
                if inside(circle, pts[k]):
                    continue
                c3 = _circle_three(pts[i], pts[j], pts[k])
                if c3 is None:  # collinear: the two farthest points span it
                    cand = [
                        _circle_two(pts[i], pts[j]),
                        _circle_two(pts[i], pts[k]),
                        _circle_two(pts[j], pts[k]),
                    ]
                    c3 = max(cand, key=lambda cr: cr[1])
                circle = c3
    (cx, cy), r = circle
    return (float(cx), float(cy)), float(r)


def _as_obstacle(i: int, ob) -> CircleObstacle:
    if isinstance(ob, CircleObstacle):
        return ob
    try:
        x, y, r = ob
    except (TypeError, ValueError):
        raise InvalidValueError(
            f"obstacles[{i}]", ob, "must be CircleObstacle or (x, y, r)"
        ) from None
    try:
        return CircleObstacle(x, y, r)
    except SceneError as e:
        raise type(e)(f"obstacles[{i}].{e.field.split('.')[-1]}", e.value, e.reason) from None


@dataclass(frozen=True)
class Scene:
    """
    Start ``(x, y)``, goal ``(x, y)``, obstacles and bounds ``((xmin, xmax), (ymin, ymax))``.

    Validation happens on construction; :meth:`check_clear` additionally checks
    start and goal against the obstacles inflated by a margin.
    """

    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[CircleObstacle, ...] = ()
    bounds: tuple[tuple[float, float], tuple[float, float]] = ((-10.0, 10.0), (-10.0, 10.0))
    name: str = field(default="", compare=False)
    #: an :class:`~mpa_planner.core.grid.OccupancyMap` whose occupied cells are obstacles too
    grid: object = field(default=None, compare=False, repr=False)
    #: a :class:`~mpa_planner.core.costfield.CostField`: the ground's traversal costs (a Nav2
    #: costmap's), which ``plan(cost_weight=...)`` adds to the path's cost
    costs: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "start", _point("start", self.start))
        object.__setattr__(self, "goal", _point("goal", self.goal))
        obs = tuple(_as_obstacle(i, ob) for i, ob in enumerate(self.obstacles or ()))
        object.__setattr__(self, "obstacles", obs)
        try:
            (x0, x1), (y0, y1) = self.bounds
        except (TypeError, ValueError):
            raise InvalidValueError(
                "bounds", self.bounds, "must be ((xmin, xmax), (ymin, ymax))"
            ) from None
        x0, x1 = _finite_float("bounds.xmin", x0), _finite_float("bounds.xmax", x1)
        y0, y1 = _finite_float("bounds.ymin", y0), _finite_float("bounds.ymax", y1)
        if not x0 < x1:
            raise InvalidValueError("bounds.x", (x0, x1), "xmin must be < xmax")
        if not y0 < y1:
            raise InvalidValueError("bounds.y", (y0, y1), "ymin must be < ymax")
        object.__setattr__(self, "bounds", ((x0, x1), (y0, y1)))
        for name in ("start", "goal"):
            px, py = getattr(self, name)
            if not (x0 <= px <= x1 and y0 <= py <= y1):
                raise OutsideBoundsError(name, (px, py), f"outside bounds {self.bounds}")
        arr = np.array([o.as_tuple() for o in obs], dtype=float).reshape(-1, 3)
        arr.setflags(write=False)
        object.__setattr__(self, "_array", arr)
        if self.grid is not None and not hasattr(self.grid, "exposed_squares"):
            raise InvalidValueError("grid", type(self.grid).__name__, "must be an OccupancyMap")
        if self.costs is not None and not hasattr(self.costs, "at"):
            raise InvalidValueError("costs", type(self.costs).__name__, "must be a CostField")

    # ------------------------------------------------------------------ helpers
    @property
    def obstacle_array(self) -> np.ndarray:
        """Obstacles as a read-only array of shape ``(K, 3)``: columns x, y, r."""
        return self._array

    @property
    def square_array(self) -> np.ndarray:
        """Return the square obstacles ``(K, 3)`` (cx, cy, half side) of the map, or none."""
        if self.grid is None:
            return np.zeros((0, 3))
        return self.grid.exposed_squares()

    @property
    def lower(self) -> np.ndarray:
        return np.array([self.bounds[0][0], self.bounds[1][0]])

    @property
    def upper(self) -> np.ndarray:
        return np.array([self.bounds[0][1], self.bounds[1][1]])

    def with_ends(self, start, goal) -> "Scene":
        """Return this scene with another start and goal (checked inside the bounds)."""
        out = copy.copy(self)
        (x0, x1), (y0, y1) = self.bounds
        for name, value in (("start", start), ("goal", goal)):
            px, py = _point(name, value)
            if not (x0 <= px <= x1 and y0 <= py <= y1):
                raise OutsideBoundsError(name, (px, py), f"outside bounds {self.bounds}")
            object.__setattr__(out, name, (px, py))
        return out

    def with_costs(self, costs) -> "Scene":
        """Return this scene with the traversal costs ``costs`` (a CostField, or None)."""
        if costs is not None and not hasattr(costs, "at"):
            raise InvalidValueError("costs", type(costs).__name__, "must be a CostField")
        out = copy.copy(self)
        object.__setattr__(out, "costs", costs)
        return out

    def check_clear(self, margin: float = 0.0) -> None:
        """Raise :class:`OccupiedError` if start or goal is within ``margin`` of an obstacle."""
        margin = _finite_float("margin", margin)
        if margin < 0:
            raise InvalidValueError("margin", margin, "must be >= 0")
        obs, sq = self.obstacle_array, self.square_array
        for name in ("start", "goal"):
            p = np.array(getattr(self, name))
            if len(obs):
                d = np.hypot(obs[:, 0] - p[0], obs[:, 1] - p[1]) - obs[:, 2]
                j = int(np.argmin(d))
                if d[j] < margin:
                    raise OccupiedError(
                        name,
                        getattr(self, name),
                        f"inside obstacle {j} {self.obstacles[j].as_tuple()} inflated by margin "
                        f"{margin:g}",
                    )
            if self.grid is not None and self._in_map(p):
                own = self.grid.cell_of(p[0], p[1])
                if self.grid.occupied[own]:  # (deep inside too: unknown space, a thick wall)
                    raise OccupiedError(name, getattr(self, name),
                                        f"is in an occupied map cell (row {own[0]}, col {own[1]})")
            if len(sq):
                d = box_distance(complex(*p), sq)
                j = int(np.argmin(d))
                if d[j] < margin or d[j] <= 0.0:  # (inside or on a cell at margin 0)
                    i_, j_ = self.grid.cell_of(sq[j, 0], sq[j, 1])
                    raise OccupiedError(
                        name,
                        getattr(self, name),
                        f"is on the edge of occupied map cell (row {i_}, col {j_})"
                        if d[j] <= 0.0 else
                        f"{d[j]:.4g} m from occupied map cell (row {i_}, col {j_}), less than "
                        f"margin {margin:g}",
                    )

    def _in_map(self, p) -> bool:
        (x0, x1), (y0, y1) = self.grid.bounds
        return x0 <= p[0] <= x1 and y0 <= p[1] <= y1

    def with_endpoints(
        self, start: Sequence[float] | None = None, goal: Sequence[float] | None = None
    ) -> "Scene":
        return Scene(
            self.start if start is None else start,
            self.goal if goal is None else goal,
            self.obstacles,
            self.bounds,
            self.name,
            self.grid,
            self.costs,
        )
