"""
Traversal cost of the ground, as Nav2's costmaps give it: what a path's cost term integrates.

A :class:`CostField` holds normalised costs ``f`` in [0, 1] at the centres of a grid of cells
(``f = c / 252`` for a Nav2 costmap cost ``c``, 1 in inscribed and lethal cells) and interpolates
them bilinearly. It comes from a Nav2 costmap as published (``nav_msgs/OccupancyGrid`` values
0-100, :meth:`CostField.from_occupancy_values`), or from the exact distance field of a scene
with Nav2's inflation formula (:meth:`CostField.from_distance`):
``c = 252 exp(-k (d - r_inscribed))`` for ``r_inscribed < d <= inflation_radius``, 253 within
the inscribed radius and 0 beyond the inflation radius (``nav2_costmap_2d``'s inflation layer,
``k`` its ``cost_scaling_factor``), ``d`` the distance to the nearest obstacle.

The path cost term is ``w * integral of f(s)^2 ds`` along the curve (m), :data:`COST_POWER` the
exponent: a metre along an inscribed edge costs ``w`` metres more, a metre at the inflation
radius ``w (e^(-k (r_inflation - r_inscribed)))^2`` (0.056 w with Nav2's defaults), beyond it
nothing. The square is what Nav2's Theta* adds a cell (NavFn adds the cost itself): it charges the
last few centimetres to a wall far more than the wide low-cost band of the inflation zone, so a
path keeps off walls and corners without paying length to leave every aisle's faint cost (the
linear form was measured too: README, *Beside Nav2's planners*). Nav2's exponential makes
``f(d1)^2 + f(d2)^2`` convex between two walls, so the cheapest line keeps to the middle of a
corridor or a door, and a path cuts a corner only where the length saved pays for it.
It shapes paths only: safety is the certificate's (the robot's disc against the obstacles),
whatever the cost says.
"""

from __future__ import annotations

import numpy as np

from .scene import InvalidValueError

__all__ = ["CostField", "NAV2_INFLATION", "COST_POWER", "nav2_costmap_cost"]

#: nav2_bringup's Jazzy inflation layer: (inflation_radius m, cost_scaling_factor 1/m)
NAV2_INFLATION = (0.70, 3.0)
#: the exponent of the normalised cost in the cost term's integrand (see the module)
COST_POWER = 2
#: cells along the longer side of the raster of a scene without a map (circles only)
RASTER_CELLS = 400


def nav2_costmap_cost(values) -> np.ndarray:
    """
    Normalised cost ``f`` in [0, 1] of ``nav_msgs/OccupancyGrid`` values of a Nav2 costmap.

    Nav2 publishes ``1 + 97 (c - 1) // 251`` for a cost ``c`` in 1..252, 99 for inscribed and
    100 for lethal cells, -1 for unknown ones; this inverts it (the middle of each value's band)
    and divides by 252. Unknown cells cost 0 (whether they may be crossed is the obstacles' say).
    """
    v = np.asarray(values)
    if v.dtype.kind in "iu" and v.size and v.min() >= -1 and v.max() <= 100:
        return _NAV2_COST_TABLE.take(v.astype(np.intp) + 1)  # (a message's int8 values)
    return _nav2_cost(v.astype(float))


def _nav2_cost(v: np.ndarray) -> np.ndarray:
    c = 1.0 + (v - 0.5) * 251.0 / 97.0
    f = np.clip(c, 1.0, 252.0) / 252.0
    f[v <= 0] = 0.0
    f[v >= 99] = 1.0
    return f


#: nav2_costmap_cost of each OccupancyGrid value -1..100 (index value + 1)
_NAV2_COST_TABLE = _nav2_cost(np.arange(-1.0, 101.0))


class CostField:
    """
    Normalised costs ``values`` ``(H, W)`` in [0, 1] at cell centres; the cost term's integrand.

    The integrand is ``values ** power`` (:data:`COST_POWER`) at the cell centres, interpolated
    bilinearly (:meth:`at`). ``resolution`` m per cell; ``origin`` (x, y) of the lower-left corner
    of cell (0, 0) (row 0 at ``y = origin[1]``). Outside the grid the nearest edge cell's value
    holds.
    """

    def __init__(self, values, resolution: float, origin=(0.0, 0.0), power: float = COST_POWER):
        v = np.asarray(values, dtype=float)
        if v.ndim != 2 or v.size == 0:
            raise InvalidValueError("costs", v.shape, "must be a non-empty 2-D array")
        if not np.all(np.isfinite(v)) or v.min() < 0.0 or v.max() > 1.0:
            raise InvalidValueError("costs", (float(v.min()), float(v.max())),
                                    "normalised costs must lie in [0, 1]")
        res = float(resolution)
        if not np.isfinite(res) or res <= 0:
            raise InvalidValueError("resolution", resolution, "must be finite and > 0")
        if not np.isfinite(power) or power <= 0:
            raise InvalidValueError("power", power, "must be finite and > 0")
        self.power = float(power)
        self.values = v
        self.values.setflags(write=False)
        self.integrand = v if self.power == 1.0 else v ** self.power  # (H, W)
        self.integrand.setflags(write=False)
        self._flat = np.ascontiguousarray(self.integrand).ravel()
        self.resolution = res
        self.origin = (float(origin[0]), float(origin[1]))
        self._at_cells = {}  # grid geometry -> the integrand at its cell centres (see at_cells)
        self._step_costs = None  # (grid geometry, weight), 1 + weight f^power (see step_costs)

    @classmethod
    def from_occupancy_values(cls, values, resolution: float, origin=(0.0, 0.0),
                              power: float = COST_POWER) -> "CostField":
        """From a Nav2 costmap as published (0-100, -1): see :func:`nav2_costmap_cost`."""
        return cls(nav2_costmap_cost(values), resolution, origin, power)

    @classmethod
    def from_distance(cls, scene, inscribed_radius: float,
                      inflation_radius: float = NAV2_INFLATION[0],
                      cost_scaling_factor: float = NAV2_INFLATION[1]) -> "CostField":
        """
        Nav2's inflation formula on the exact distance field of ``scene`` (see the module).

        On a map: at the map's cell centres, the distance to the nearest occupied square (and
        circle); without one, on a raster of the bounds (:data:`RASTER_CELLS` on the longer side).
        """
        for name, value in (("inscribed_radius", inscribed_radius),
                            ("inflation_radius", inflation_radius),
                            ("cost_scaling_factor", cost_scaling_factor)):
            if not np.isfinite(value) or value < 0:
                raise InvalidValueError(name, value, "must be finite and >= 0")
        grid = scene.grid
        if grid is not None:
            res, origin = grid.resolution, grid.origin
            h, w = grid.occupied.shape
            grid.require_reach(inflation_radius)  # (beyond it the cost is 0)
            d = grid.centre_clearance().astype(float)
        else:
            (x0, x1), (y0, y1) = scene.bounds
            res = max(x1 - x0, y1 - y0) / RASTER_CELLS
            h, w = int(np.ceil((y1 - y0) / res)), int(np.ceil((x1 - x0) / res))
            origin = (x0, y0)
            d = np.full((h, w), np.inf)
        circles = scene.obstacle_array
        if len(circles):
            cx = origin[0] + (np.arange(w) + 0.5) * res
            cy = origin[1] + (np.arange(h) + 0.5) * res
            for row0 in range(0, h, 64):  # rows in chunks: memory (64 W K)
                yy = cy[row0:row0 + 64, None, None]
                dc = np.hypot(cx[None, :, None] - circles[:, 0], yy - circles[:, 1])
                dc = (dc - circles[:, 2]).min(axis=2)
                d[row0:row0 + 64] = np.minimum(d[row0:row0 + 64], dc)
        d = np.maximum(d, 0.0)
        f = np.exp(-cost_scaling_factor * (d - inscribed_radius))
        f = np.where(d <= inscribed_radius, 1.0, np.minimum(f, 1.0))
        f[d > inflation_radius] = 0.0
        return cls(f, res, origin)

    def at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Return the integrand ``f^power`` bilinear at points ``x``, ``y`` (equal shapes, m)."""
        res = self.resolution
        h, w = self.values.shape
        u = (np.asarray(x, float) - self.origin[0]) / res - 0.5
        v = (np.asarray(y, float) - self.origin[1]) / res - 0.5
        np.clip(u, 0.0, w - 1.0, out=u)
        np.clip(v, 0.0, h - 1.0, out=v)
        c0 = np.minimum(u.astype(np.intp), max(w - 2, 0))
        r0 = np.minimum(v.astype(np.intp), max(h - 2, 0))
        fu, fv = u - c0, v - r0
        i = r0 * w + c0
        dc, dr = (1 if w > 1 else 0), (w if h > 1 else 0)
        s = self._flat
        top = s.take(i) * (1.0 - fu) + s.take(i + dc) * fu
        bottom = s.take(i + dr) * (1.0 - fu) + s.take(i + dr + dc) * fu
        return top * (1.0 - fv) + bottom * fv

    def at_cells(self, grid) -> np.ndarray:
        """
        ``(H, W)`` integrand at the cell centres of ``grid`` (an OccupancyMap), read-only, kept.

        :attr:`integrand` itself when the grids coincide (a costmap's costs on its own cells).
        """
        key = (grid.occupied.shape, grid.resolution, grid.origin)
        got = self._at_cells.get(key)
        if got is None:
            if key == (self.values.shape, self.resolution, self.origin):
                got = self.integrand
            else:
                rows, cols = np.indices(grid.occupied.shape)
                c = grid.cell_centres(rows.ravel(), cols.ravel())
                got = self.at(c[:, 0].copy(), c[:, 1].copy()).reshape(grid.occupied.shape)
                got.setflags(write=False)
            if len(self._at_cells) >= 4:
                self._at_cells.pop(next(iter(self._at_cells)))
            self._at_cells[key] = got
        return got

    def step_costs(self, grid, weight: float) -> np.ndarray:
        """
        ``(H, W)`` ``1 + weight f^power`` at ``grid``'s cell centres: a grid route's cost a metre.

        Read-only, kept for the last weight asked (a robot plans at one).
        """
        key = (grid.occupied.shape, grid.resolution, grid.origin, float(weight))
        got = self._step_costs
        if got is None or got[0] != key:
            values = 1.0 + float(weight) * self.at_cells(grid)
            values.setflags(write=False)
            got = self._step_costs = (key, values)
        return got[1]

    def integral(self, path: np.ndarray) -> float:
        """``integral of f^power ds`` (m) along the polyline ``path`` ``(K, 2)`` (trapezoids)."""
        p = np.asarray(path, float).reshape(-1, 2)
        if len(p) < 2:
            return 0.0
        g = self.at(p[:, 0].copy(), p[:, 1].copy())
        seg = np.hypot(*np.diff(p, axis=0).T)
        return float(np.sum(seg * 0.5 * (g[:-1] + g[1:])))
