"""Occupancy grids -> circles, in the spirit of the paper's circumscribed circles.

Each occupied region is covered by circles of bounded radius: the circle
circumscribing one cell (radius res/sqrt(2), reaching 0.21 cells past the
cell's sides) or a 2x2 block of cells (radius res*sqrt(2), 0.41 cells past).
A circle therefore never reaches more than half a cell into free space, so
no free corridor wider than one cell (plus the planner's margin, which is
added to every radius) is closed off. Only boundary cells are kept (occupied
cells with a free 8-neighbour): a curve cannot reach an interior cell without
crossing a boundary circle, so nothing is lost for the certificate.

Grid convention (nav_msgs/OccupancyGrid): row-major ``data[row, col]``, cell
(col, row) has its centre at ``origin + R(yaw) ((col + 0.5) res, (row + 0.5) res)``;
values 0..100 are occupancy probabilities in percent, -1 unknown.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scene import InvalidValueError

__all__ = ["GridCircles", "grid_to_circles"]


@dataclass(frozen=True)
class GridCircles:
    """``circles`` ``(K, 3)`` (x, y, r) in the map frame; ``bounds`` ((xmin, xmax), (ymin, ymax)) of the map."""

    circles: np.ndarray
    bounds: tuple
    occupied_cells: int
    boundary_cells: int


def grid_to_circles(data, width: int, height: int, resolution: float, origin=(0.0, 0.0, 0.0),
                    occupied_threshold: int = 65, unknown_is_occupied: bool = True) -> GridCircles:
    """Circles covering the occupied cells of a grid.

    ``data``: ``width * height`` values (row-major) or an array ``(height, width)``;
    ``origin``: (x, y, yaw) of the lower-left corner of cell (0, 0);
    a cell is occupied when its value >= ``occupied_threshold`` (or unknown, if so chosen).
    """
    width, height = int(width), int(height)
    if width <= 0 or height <= 0:
        raise InvalidValueError("map.info.width/height", (width, height), "must be > 0")
    resolution = float(resolution)
    if not math.isfinite(resolution) or resolution <= 0:
        raise InvalidValueError("map.info.resolution", resolution, "must be finite and > 0")
    ox, oy, yaw = (float(v) for v in origin)
    if not all(math.isfinite(v) for v in (ox, oy, yaw)):
        raise InvalidValueError("map.info.origin", origin, "is not finite")
    grid = np.asarray(data, dtype=np.int16)
    if grid.size != width * height:
        raise InvalidValueError("map.data", f"{grid.size} values", f"expected width * height = {width * height}")
    grid = grid.reshape(height, width)
    occ = grid >= int(occupied_threshold)
    if unknown_is_occupied:
        occ |= grid < 0
    n_occ = int(occ.sum())
    # boundary: occupied with a non-occupied 8-neighbour (outside the map counts as free)
    pad = np.pad(occ, 1, constant_values=False)
    interior = np.ones_like(occ)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                interior &= pad[1 + dr:1 + dr + height, 1 + dc:1 + dc + width]
    keep = occ & ~interior
    # 2x2 blocks fully kept, at even offsets
    he, we = height + (height % 2), width + (width % 2)
    k2 = np.zeros((he, we), dtype=bool)
    k2[:height, :width] = keep
    block = k2[0::2, 0::2] & k2[1::2, 0::2] & k2[0::2, 1::2] & k2[1::2, 1::2]
    br, bc = np.nonzero(block)
    covered = np.zeros_like(k2)
    for dr in (0, 1):
        for dc in (0, 1):
            covered[2 * br + dr, 2 * bc + dc] = True
    sr, sc = np.nonzero(keep & ~covered[:height, :width])
    # centres in grid coordinates (metres from the origin, unrotated)
    gx = np.r_[(2 * bc + 1.0) * resolution, (sc + 0.5) * resolution]
    gy = np.r_[(2 * br + 1.0) * resolution, (sr + 0.5) * resolution]
    r = np.r_[np.full(len(br), math.sqrt(2.0) * resolution), np.full(len(sr), resolution / math.sqrt(2.0))]
    c, s = math.cos(yaw), math.sin(yaw)
    x = ox + c * gx - s * gy
    y = oy + s * gx + c * gy
    corners = np.array([[0, 0], [width, 0], [0, height], [width, height]], dtype=float) * resolution
    cx = ox + c * corners[:, 0] - s * corners[:, 1]
    cy = oy + s * corners[:, 0] + c * corners[:, 1]
    bounds = ((float(cx.min()), float(cx.max())), (float(cy.min()), float(cy.max())))
    return GridCircles(np.column_stack([x, y, r]), bounds, n_occ, int(keep.sum()))
