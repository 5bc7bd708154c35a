"""
An any-angle length reference for the map benchmark: Lazy Theta* on the inflated grid.

Written here, independent of the planner: the free cells are those whose centre is at least
``margin`` from every occupied cell's square (from scipy's Euclidean distance transform of the
occupied cell centres, less half a cell: an optimistic bound, so the free space is never narrower
than the planner's). A path through free cells may pass up to half a cell closer than the margin,
so the grid can be cut into ``upsample`` x ``upsample`` sub-cells first. Line of sight between
two cell centres is tested on the free cells that the segment passes (sampled every quarter
cell, and the cell pairs it slips between diagonally).
Lazy Theta* (Nash, Koenig and Tovey, 2010) keeps a node's parent as far back as line of sight
allows; its paths are any-angle and, on such grids, typically within a fraction of a percent of
the true shortest path.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from scipy import ndimage

__all__ = ["InflatedGrid", "theta_star"]

#: samples per cell along a line of sight
LOS_SAMPLES_PER_CELL = 4


class InflatedGrid:
    """Free cells ``(H, W)`` of an occupancy grid at a margin (see the module docstring)."""

    def __init__(self, occupied: np.ndarray, resolution: float, origin, margin: float,
                 upsample: int = 1):
        self.res = float(resolution) / upsample
        self.origin = (float(origin[0]), float(origin[1]))
        occ = np.asarray(occupied, dtype=bool)
        if upsample > 1:  # sub-cells, so that the inflation follows a margin below a cell
            occ = np.kron(occ, np.ones((upsample, upsample), dtype=bool))
        if occ.any():
            d = ndimage.distance_transform_edt(~occ) * self.res      # centre to occupied centre
            self.free = (d - 0.5 * self.res >= margin) & ~occ
        else:
            self.free = np.ones(occ.shape, dtype=bool)
        self.h, self.w = occ.shape

    def cell(self, x: float, y: float):
        """Return ``(row, col)`` of the cell holding a point."""
        return (int(math.floor((y - self.origin[1]) / self.res)),
                int(math.floor((x - self.origin[0]) / self.res)))

    def sees(self, a, b) -> bool:
        """Tell whether the segment between points ``a``, ``b`` (row, col, in cells) is free."""
        (r0, c0), (r1, c1) = a, b
        n = int(max(abs(r1 - r0), abs(c1 - c0)) * LOS_SAMPLES_PER_CELL) + 2
        t = np.linspace(0.0, 1.0, n)
        ri = np.floor(r0 + t * (r1 - r0)).astype(int)
        ci = np.floor(c0 + t * (c1 - c0)).astype(int)
        if not self.free[ri, ci].all():
            return False
        # a diagonal slip between two blocked cells that touch at a corner
        dr, dc = np.diff(ri), np.diff(ci)
        both = np.flatnonzero((dr != 0) & (dc != 0))
        if len(both):
            rows, cols = ri[both], ci[both]
            if not (self.free[rows + dr[both], cols] | self.free[rows, cols + dc[both]]).all():
                return False
        return True


_STEPS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def theta_star(grid: InflatedGrid, start, goal) -> float:
    """
    Return the Lazy Theta* path length (m) from point ``start`` to point ``goal`` (inf if none).

    Nodes are cell centres, except the start and goal cells', which are the points themselves.
    """
    s, g = grid.cell(*start), grid.cell(*goal)
    if not (grid.free[s] and grid.free[g]):
        return math.inf
    free, h, w = grid.free, grid.h, grid.w
    ends = {s: ((start[1] - grid.origin[1]) / grid.res, (start[0] - grid.origin[0]) / grid.res),
            g: ((goal[1] - grid.origin[1]) / grid.res, (goal[0] - grid.origin[0]) / grid.res)}

    def at(c):
        return ends.get(c, (c[0] + 0.5, c[1] + 0.5))

    def dist(a, b):
        pa, pb = at(a), at(b)
        return math.hypot(pa[0] - pb[0], pa[1] - pb[1])

    if s == g or grid.sees(at(s), at(g)):
        return math.dist(start, goal)
    gcost = {s: 0.0}
    parent = {s: s}
    closed = set()
    heap = [(dist(s, g), s)]
    while heap:
        _, node = heapq.heappop(heap)
        if node in closed:
            continue
        par = parent[node]
        if par != node and not grid.sees(at(par), at(node)):     # lazy: repair the parent
            best, bp = math.inf, None
            for dr, dc in _STEPS:
                nb = (node[0] + dr, node[1] + dc)
                if nb in closed and gcost[nb] + dist(nb, node) < best:
                    best, bp = gcost[nb] + dist(nb, node), nb
            gcost[node], parent[node] = best, bp
        closed.add(node)
        if node == g:
            return gcost[g] * grid.res
        pp = parent[node]
        for dr, dc in _STEPS:
            nb = (node[0] + dr, node[1] + dc)
            if not (0 <= nb[0] < h and 0 <= nb[1] < w) or nb in closed or not free[nb]:
                continue
            if dr and dc and not (free[node[0] + dr, node[1]] and free[node[0], node[1] + dc]):
                continue                                          # no corner cutting
            cand = gcost[pp] + dist(pp, nb)                       # through the parent (lazy)
            if cand < gcost.get(nb, math.inf):
                gcost[nb], parent[nb] = cand, pp
                heapq.heappush(heap, (cand + dist(nb, g), nb))
    return math.inf
