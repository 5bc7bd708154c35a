"""
Nav2's costmap as the planner's obstacles, ROS-free: a threshold, unknown cells, and a way out.

A :class:`Costmap` holds the values of a ``nav_msgs/OccupancyGrid`` published by Nav2's
costmap (0 free, 1-98 inflation, 99 inscribed, 100 lethal, -1 unknown). Cells with a cost of at
least ``threshold`` are obstacles (unknown ones too unless ``allow_unknown``), exactly as squares
(:class:`~mpa_planner.core.grid.OccupancyMap`).

A robot parked by a wall has its centre in the inflation zone. As Nav2's planners do, it still
gets a path out: :meth:`Costmap.grid_for` frees the non-lethal obstacle cells around such a start
(or goal), within the distance to the nearest cell that keeps the margin plus the margin and a
cell, so that the straight way out is open; lethal cells always stay. A start or goal in a lethal
cell is refused (:class:`~mpa_planner.core.scene.OccupiedError`).
"""

from __future__ import annotations

import numpy as np

from .core.grid import OccupancyMap
from .core.scene import OccupiedError

__all__ = ["Costmap", "LETHAL"]

#: the lethal cost in a nav_msgs/OccupancyGrid published by Nav2 (254 in the costmap itself)
LETHAL = 100


class Costmap:
    """
    A costmap's obstacles at ``threshold`` (see the module docstring).

    ``values`` ``(H, W)`` int -1..100 (row 0 at ``y = origin[1]``); ``resolution`` m per cell;
    ``origin`` (x, y) of the lower-left corner of cell (0, 0).
    """

    def __init__(self, values, resolution: float, origin, *, threshold: int, allow_unknown: bool):
        v = np.asarray(values)
        unknown = v < 0
        blocked = v >= threshold
        lethal = v >= LETHAL
        if not allow_unknown:
            blocked |= unknown
            lethal |= unknown
        self.grid = OccupancyMap(blocked, resolution, origin)
        self.lethal = lethal
        self.lethal.setflags(write=False)
        self.threshold, self.allow_unknown = int(threshold), bool(allow_unknown)

    def same_obstacles(self, other: "Costmap | None") -> bool:
        """Return True when ``other`` has the same cells, resolution and origin as obstacles."""
        return (
            other is not None
            and other.grid.resolution == self.grid.resolution
            and other.grid.origin == self.grid.origin
            and np.array_equal(other.grid.occupied, self.grid.occupied)
            and np.array_equal(other.lethal, self.lethal)
        )

    def grid_for(self, points, margin: float) -> OccupancyMap:
        """
        Return the obstacles to plan with between ``points`` (``[(field, (x, y)), ...]``).

        The costmap's own grid when every point keeps ``margin``; else a copy with the non-lethal
        obstacle cells around each point that does not freed (see the module docstring). Raises
        OccupiedError for a point in a lethal cell.
        """
        g = self.grid
        freed = None
        for field, (x, y) in points:
            (x0, x1), (y0, y1) = g.bounds
            if not (x0 <= x <= x1 and y0 <= y <= y1):
                continue  # the scene says it is outside
            i, j = g.cell_of(x, y)
            if self.lethal[i, j]:
                raise OccupiedError(
                    field, (x, y), f"is in a lethal costmap cell (row {i}, column {j})"
                )
            low, _ = g.clearance_bounds(np.array([[x, y]]))
            if low[0] >= margin and low[0] > 0.0:
                continue
            disc = self._escape_disc(x, y, margin)
            if disc is not None:
                freed = disc if freed is None else freed | disc
        if freed is None:
            return g
        return OccupancyMap(g.occupied & ~freed, g.resolution, g.origin)

    def _escape_disc(self, x: float, y: float, margin: float):
        """``(H, W)`` bool: non-lethal obstacle cells to free so that ``(x, y)`` can get out."""
        g = self.grid
        res = g.resolution
        ok_rows, ok_cols = np.nonzero(
            (g.centre_clearance() >= margin + res) & ~g.occupied
        )  # cells whose whole neighbourhood keeps the margin
        if not len(ok_rows):
            return None
        centres = g.cell_centres(ok_rows, ok_cols)
        dist = float(np.min(np.hypot(centres[:, 0] - x, centres[:, 1] - y)))
        radius = dist + margin + res
        rows, cols = np.indices(g.occupied.shape)
        cx = g.origin[0] + (cols + 0.5) * res
        cy = g.origin[1] + (rows + 0.5) * res
        return g.occupied & ~self.lethal & (np.hypot(cx - x, cy - y) <= radius)
