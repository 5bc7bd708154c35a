"""
Nav2's costmap as the planner's obstacles and costs, ROS-free: threshold, unknown cells, way out.

A :class:`Costmap` holds the values of a ``nav_msgs/OccupancyGrid`` published by Nav2's
costmap (0 free, 1-98 inflation, 99 inscribed, 100 lethal, -1 unknown). Cells with a cost of at
least ``threshold`` (100 by default: the lethal ones) are obstacles (unknown ones too unless
``allow_unknown``), exactly as squares (:class:`~mpa_planner.core.grid.OccupancyMap`); the planner
keeps the robot's disc (``robot_radius + safety_distance``) off them, and its certificate proves
it. The costs themselves (:attr:`Costmap.costs`, a :class:`~mpa_planner.core.costfield.CostField`)
shape the path through the planner's cost term.

A robot parked by a wall has its centre closer to the lethal cells than the margin. As Nav2's
planners do, it still gets a path out: :meth:`Costmap.escape_point` gives the nearest point that
keeps the margin which a straight segment reaches without ever coming closer to a lethal cell than
the robot already is; the plan starts there and the path begins with that segment (the same for a
goal, at the end). A start or goal in a lethal cell is refused
(:class:`~mpa_planner.core.scene.OccupiedError`).
"""

from __future__ import annotations

import numpy as np

from ..core.costfield import CostField
from ..core.geometry import polyline_clearance
from ..core.grid import OccupancyMap
from ..core.scene import OccupiedError

__all__ = ["Costmap", "LETHAL", "ESCAPE_CELLS"]

#: the lethal cost in a nav_msgs/OccupancyGrid published by Nav2 (254 in the costmap itself)
LETHAL = 100
#: how far (cells, beyond the margin) from a start or goal its escape point may be
ESCAPE_CELLS = 4
#: a start or goal with less room than this (cells) beyond the margin starts (ends) at an escape
#: point with this much room: the curve's certificate needs a little room where it begins, and a
#: cost-aware curve could not bend away from the wall without it
ESCAPE_ROOM_CELLS = 2


class Costmap:
    """
    A costmap's obstacles at ``threshold`` (see the module docstring).

    ``values`` ``(H, W)`` int -1..100 (row 0 at ``y = origin[1]``); ``resolution`` m per cell;
    ``origin`` (x, y) of the lower-left corner of cell (0, 0). ``previous``: the costmap it
    follows, whose clearance lattice it updates where cells changed (see OccupancyMap).
    """

    def __init__(self, values, resolution: float, origin, *, threshold: int, allow_unknown: bool,
                 previous: "Costmap | None" = None):
        v = np.asarray(values)
        unknown = v < 0
        blocked = v >= threshold
        lethal = v >= LETHAL
        if not allow_unknown:
            blocked |= unknown
            lethal |= unknown
        # a costmap after another (Nav2's, every cycle) updates its lattice where cells changed
        self.grid = OccupancyMap(blocked, resolution, origin,
                                 previous=previous.grid if previous is not None else None)
        self.lethal = lethal
        self.lethal.setflags(write=False)
        self.threshold, self.allow_unknown = int(threshold), bool(allow_unknown)
        self._values = v
        self._costs = None

    @property
    def values(self) -> np.ndarray:
        """``(H, W)`` the OccupancyGrid values it was made from (not to be changed)."""
        return self._values

    def updated(self, x: int, y: int, patch) -> "Costmap":
        """
        Return the costmap with the cells ``[y, y + h) x [x, x + w)`` set to ``patch`` ``(h, w)``.

        As Nav2's partial updates (map_msgs/OccupancyGridUpdate): its derived data is updated
        from this one's where cells changed.
        """
        values = self._values.copy()
        h, w = patch.shape
        values[y:y + h, x:x + w] = patch
        return Costmap(values, self.grid.resolution, self.grid.origin, threshold=self.threshold,
                       allow_unknown=self.allow_unknown, previous=self)

    @property
    def costs(self) -> CostField:
        """Return the normalised costs of the cells (made on first use; see costfield.py)."""
        if self._costs is None:
            self._costs = CostField.from_occupancy_values(
                self._values, self.grid.resolution, self.grid.origin)
        return self._costs

    def same_obstacles(self, other: "Costmap | None") -> bool:
        """Return True when ``other`` has the same cells, costs, resolution and origin."""
        return (
            other is not None
            and other.grid.resolution == self.grid.resolution
            and other.grid.origin == self.grid.origin
            and np.array_equal(other.grid.occupied, self.grid.occupied)
            and np.array_equal(other.lethal, self.lethal)
            and np.array_equal(other._values, self._values)
        )

    def clearance_of(self, x: float, y: float) -> float:
        """Exact distance (m) from ``(x, y)`` to the obstacle cells' squares (inf: none)."""
        g = self.grid
        squares = g.exposed_squares()
        if not len(squares):
            return float("inf")
        _, hi = g.clearance_bounds(np.array([[x, y]], float))
        tree = g.square_tree()
        h = float(squares[0, 2])
        if np.isfinite(hi[0]):  # the squares that can be the nearest: centres within hi + h sqrt 2
            near = tree.query_ball_point((x, y), float(hi[0]) + h * np.sqrt(2.0) + 1e-9)
        else:
            near = [tree.query((x, y))[1]]
            d0 = float(np.hypot(*(squares[near[0], :2] - (x, y))))
            near = tree.query_ball_point((x, y), d0 + h * np.sqrt(2.0) + 1e-9)
        sq = squares[np.asarray(near, dtype=np.intp)]
        dx = np.maximum(np.abs(sq[:, 0] - x) - sq[:, 2], 0.0)
        dy = np.maximum(np.abs(sq[:, 1] - y) - sq[:, 2], 0.0)
        return float(np.hypot(dx, dy).min())

    def escape_point(self, field: str, point, margin: float):
        """
        Return where a plan from (or to) ``point`` ``(x, y)`` starts (ends), or None.

        None when it keeps ``margin`` and ESCAPE_ROOM_CELLS more.
        Else ``(x, y)`` of the nearest cell centre that keeps that much and that the straight
        segment from ``point`` reaches without coming closer to the obstacle cells than the
        margin, or than ``point`` is when it is closer (checked exactly), within ESCAPE_CELLS
        cells beyond the margin; None as well when there is none but ``point`` keeps the margin.
        Raises OccupiedError in a lethal (or blocked) cell, or closer than the margin with no such
        point.
        """
        g = self.grid
        x, y = float(point[0]), float(point[1])
        (x0, x1), (y0, y1) = g.bounds
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            return None  # the scene says it is outside
        i, j = g.cell_of(x, y)
        if self.lethal[i, j] or g.occupied[i, j]:
            raise OccupiedError(
                field, (x, y), f"is in a lethal costmap cell (row {i}, column {j})"
                if self.lethal[i, j] else f"is in a costmap cell of cost >= {self.threshold} "
                f"(row {i}, column {j})")
        here = self.clearance_of(x, y)
        res = g.resolution
        room = margin + ESCAPE_ROOM_CELLS * res
        g.require_reach(room)
        if here >= room:
            return None
        keep = min(here, margin)
        reach = room - here + ESCAPE_CELLS * res
        k = int(np.ceil(reach / res)) + 1
        rows = np.arange(max(i - k, 0), min(i + k + 1, g.occupied.shape[0]))
        cols = np.arange(max(j - k, 0), min(j + k + 1, g.occupied.shape[1]))
        rr, cc = np.meshgrid(rows, cols, indexing="ij")
        ok = g.centre_clearance()[rr, cc] >= room
        centres = g.cell_centres(rr[ok], cc[ok])
        dist = np.hypot(centres[:, 0] - x, centres[:, 1] - y)
        near = dist <= reach
        centres, dist = centres[near], dist[near]
        squares = g.exposed_squares()
        for c in centres[np.argsort(dist, kind="stable")][:64]:
            seg = np.array([complex(x, y), complex(c[0], c[1])])
            clr, _ = polyline_clearance(seg, np.zeros((0, 3)), squares=squares, grid=g)
            if clr >= keep * (1.0 - 1e-9):
                return float(c[0]), float(c[1])
        if here >= margin:  # it keeps the margin: the plan starts (ends) there itself
            return None
        raise OccupiedError(field, (x, y), f"is {here:.3g} m from a costmap obstacle cell, "
                            f"under the margin {margin:.3g} m, with no straight way out")
