"""
Occupancy grids as the planner's obstacles: free space exactly as the map says.

An :class:`OccupancyMap` keeps the map's occupied cells as squares. The
planner's obstacles are the *exposed* squares (occupied cells with a free
4-neighbour inside the map): every point of the occupied region's boundary
that free space touches lies on one of them, so the distance from a free
point to the exposed squares *is* its distance to the occupied cells, and a
curve can reach no occupied cell without entering an exposed square. Nothing
is narrowed: a 1-cell door leaves ``1 - 2 m`` cells to a robot of margin
``m`` (in cells). The certified objective and the clearances treat the
squares exactly (:mod:`~mpa_planner.core.geometry`).

Grid convention (``nav_msgs/OccupancyGrid``): ``data`` ``(H, W)`` row-major,
row 0 at ``y = origin[1]``; cell ``(i, j)`` (row, column) covers
``[ox + j res, ox + (j + 1) res] x [oy + i res, oy + (i + 1) res]``; values
0..100 are occupancy in percent, -1 unknown.

:meth:`OccupancyMap.clearance_lattice` is the exact distance from every point
of the half-cell lattice (cell corners, edge midpoints and centres) to the
occupied squares: the closest point of a square to a lattice point is itself
on the lattice, so a Euclidean distance transform of the lattice points that
occupied squares cover gives it exactly. It is capped at :attr:`OccupancyMap.lattice_cap`
(a value of the cap means "at least that far"; planning needs no more), which makes it local:
a map made ``from_previous`` a map that differs in a few cells (a costmap's moving obstacle)
recomputes the lattice only within the cap of the changed cells and copies the rest.
"""

from __future__ import annotations

import itertools
import math
import os
import threading
from collections import OrderedDict

import numpy as np
from scipy import ndimage

from .cell_update import changed_box, grown
from .scene import InvalidValueError, Scene

__all__ = ["OccupancyMap", "scene_from_grid", "load_map_file", "map_from_grid"]

#: maps with more cells are refused: a memory guard (the clearance lattice of 25 M cells takes ~0.8
#: GB
#: while it is built); a 1000 x 1700 warehouse map has 1.7 M
MAX_CELLS = 25_000_000
#: margins whose route structures (:meth:`OccupancyMap.per_margin`) a map keeps, the latest used
PER_MARGIN_KEPT = 2
#: relative rounding of the float32 clearance lattice allowed for in :meth:`clearance_bounds`
LATTICE_ROUNDING = 2.0**-22
#: the clearance lattice is exact up to this distance (m), or LATTICE_CAP_CELLS cells if more
#: (beyond it "at least the cap"); margins, escape rooms and inflation radii must stay below it
#: (:meth:`OccupancyMap.require_reach` lifts it when one does not)
LATTICE_CAP_M = 2.0
LATTICE_CAP_CELLS = 8
#: a map made from a previous one recomputes its lattice locally when the changed cells' box,
#: grown by twice the cap, covers at most this fraction of the map (else it builds it whole)
LOCAL_UPDATE_FRACTION = 0.3


_SERIALS = itertools.count()


class OccupancyMap:
    """
    The occupied cells of a grid (read-only), with the derived data the planner needs.

    ``occupied`` ``(H, W)`` bool; ``resolution`` m per cell; ``origin`` (x, y) of the
    lower-left corner of cell (0, 0). Derived data is computed on first use and kept.
    """

    def __init__(self, occupied: np.ndarray, resolution: float, origin=(0.0, 0.0), *,
                 previous: "OccupancyMap | None" = None):
        occ = np.array(occupied, dtype=bool)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise InvalidValueError(
                "map.data", f"shape {occ.shape}", "must be a non-empty (H, W) grid"
            )
        if occ.size > MAX_CELLS:
            raise InvalidValueError(
                "map.data", f"{occ.shape[0]}x{occ.shape[1]} cells", f"more than {MAX_CELLS} cells"
            )
        occ.setflags(write=False)
        self.occupied = occ
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.height, self.width = occ.shape
        self._lock = threading.RLock()
        self._cache: dict = {}
        #: m, the clearance lattice's cap (see the module docstring)
        self.lattice_cap = max(LATTICE_CAP_M, LATTICE_CAP_CELLS * self.resolution)
        #: what the lattice was updated from, if anything (kept until the lattice is built)
        self._previous = previous if self._same_frame(previous) else None
        #: this map's number in the process, and that of the map it follows (None: none), which
        #: a copy elsewhere updates its lattice from (see mpa_planner.app.plan_process)
        self.serial = next(_SERIALS)
        self.follows = self._previous.serial if self._previous is not None else None
        #: the route structures of the map before, by margin, until this map builds its own at
        #: that margin (patched from them where few cells changed: route.py, cell_update.py)
        self._prior_margins = self._previous.kept_margins() if self._previous is not None else {}
        #: the map before's occupied cells (the lattice and the exposed squares are patched where
        #: they changed: :meth:`_changed_cells`) and exposed squares (if it had them, until this
        #: map has its own)
        self._prior_occupied = self._previous.occupied if self._previous is not None else None
        self._prior_exposed = None
        if self._previous is not None:
            with self._previous._lock:
                self._prior_exposed = self._previous._cache.get("exposed_cells")
        #: lattice points recomputed by the last build (tests, benchmarks)
        self.lattice_points_built = 0

    def _same_frame(self, other) -> bool:
        return (isinstance(other, OccupancyMap) and other.occupied.shape == self.occupied.shape
                and other.resolution == self.resolution and other.origin == self.origin)

    def require_reach(self, distance: float) -> None:
        """
        Make the clearance lattice exact up to ``distance`` (m) and two cells more.

        A margin, escape room or inflation radius beyond :attr:`lattice_cap` lifts the cap (the
        lattice is built again, uncapped).
        """
        need = float(distance) + 2.0 * self.resolution
        with self._lock:
            if need <= self.lattice_cap:
                return
            self.lattice_cap = np.inf
            self._previous = None
            for key in ("lattice",):
                self._cache.pop(key, None)

    # ------------------------------------------------------------------ geometry
    @property
    def bounds(self) -> tuple:
        """((xmin, xmax), (ymin, ymax)) of the map's extent, m."""
        ox, oy = self.origin
        return ((ox, ox + self.width * self.resolution), (oy, oy + self.height * self.resolution))

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, column) of the cell holding ``(x, y)``, clipped to the map."""
        j = int(math.floor((x - self.origin[0]) / self.resolution))
        i = int(math.floor((y - self.origin[1]) / self.resolution))
        return min(max(i, 0), self.height - 1), min(max(j, 0), self.width - 1)

    def cell_centres(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """World coordinates ``(n, 2)`` of the centres of cells ``(rows, cols)``."""
        res = self.resolution
        return np.column_stack(
            [
                self.origin[0] + (np.asarray(cols) + 0.5) * res,
                self.origin[1] + (np.asarray(rows) + 0.5) * res,
            ]
        )

    def _cached(self, key, build):
        with self._lock:
            if key not in self._cache:
                self._cache[key] = build()
            return self._cache[key]

    def per_margin(self, margin: float, build):
        """
        Return ``build()`` for ``margin``, kept for the last PER_MARGIN_KEPT margins asked.

        For derived data that depends on the margin too (the route's free cells and their
        components): a robot plans at one margin, a margin sweep does not fill the memory.
        """
        with self._lock:
            kept = self._cache.setdefault("per_margin", OrderedDict())
            if margin in kept:
                kept.move_to_end(margin)
                return kept[margin]
        value = build()  # outside the lock: a plan at another margin need not wait
        with self._lock:
            kept[margin] = value
            while len(kept) > PER_MARGIN_KEPT:
                kept.popitem(last=False)
            return value

    def built(self) -> frozenset:
        """Return the names of the derived data built so far (``"lattice"``, ``"squares"``...)."""
        with self._lock:
            return frozenset(self._cache)

    def prior_per_margin(self, margin: float):
        """Return what :meth:`per_margin` built at ``margin`` on the map before (once), or None."""
        with self._lock:
            return self._prior_margins.pop(margin, None)

    def kept_margins(self) -> dict:
        """Return ``{margin: what per_margin built}`` for the margins kept, oldest first."""
        with self._lock:
            return dict(self._cache.get("per_margin", {}))

    def free_components(self) -> np.ndarray:
        """
        ``(H, W)`` int32 labels of the 8-connected components of the free cells (0: occupied).

        Every path through free space, at any margin, crosses cells of one component (a step
        from a cell to the next passes an edge or a corner they share), kept.
        """
        return self._cached("free_components", lambda: ndimage.label(
            ~self.occupied, structure=np.ones((3, 3), dtype=bool))[0])

    def _exposed_cells(self):
        """
        Return the rows and columns ``(K,)`` of the exposed squares, row by row (kept).

        Patched from the map before's where few cells changed (the cells within one of them).
        """

        def build():
            prior, self._prior_exposed = self._prior_exposed, None
            if prior is not None:
                changed = self._changed_cells()
                if changed is None:
                    return prior
                box = grown(changed, 1, self.occupied.shape)  # (their 4-neighbours too)
                area = (box[1] - box[0]) * (box[3] - box[2])
                if area <= LOCAL_UPDATE_FRACTION * self.occupied.size:
                    return _patched_exposed(self.occupied, prior, box)
            return _exposed(self.occupied, (0, self.height, 0, self.width))

        return self._cached("exposed_cells", build)

    def _changed_cells(self):
        """
        Return the box ``(r0, r1, c0, c1)`` of the cells that differ from the map before's (kept).

        None when none differ; only for a map made after another (``previous``).
        """

        def build():
            box = changed_box(self.occupied, self._prior_occupied)
            self._prior_occupied = None  # (the box is kept instead)
            return box

        return self._cached("changed_cells", build)

    def exposed_index(self) -> np.ndarray:
        """Return ``(H, W)`` int32: each exposed square's row in :meth:`exposed_squares` or -1."""

        def build():
            rows, cols = self._exposed_cells()
            out = np.full(self.occupied.shape, -1, dtype=np.int32)
            out[rows, cols] = np.arange(len(rows), dtype=np.int32)
            out.setflags(write=False)
            return out

        return self._cached("exposed_index", build)

    def squares_near(self, pts: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray] | None:
        """
        Return the pairs ``(ii, kk)`` of points and exposed squares whose centre is within reach.

        Point ``pts[ii]`` ``(P, 2)`` and square ``kk`` (its row in :meth:`exposed_squares`) with
        the square's centre within ``radius`` (m, scalar or ``(P,)``) of the point: what a ball
        query of :meth:`square_tree` gives (a hair more at the edge), found by the cells around
        each point (no tree). None when a radius reaches more than NEAR_MAX_CELLS cells.
        """
        res = self.resolution
        radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(pts),))
        if not len(pts):
            return np.zeros(0, np.intp), np.zeros(0, np.intp)
        if not np.isfinite(radius.max()) or np.ceil(radius.max() / res) + 1 > NEAR_MAX_CELLS:
            return None
        reach = np.ceil(radius / res).astype(np.intp) + 1  # each point's cells around its own
        index = self.exposed_index()
        u = (pts[:, 0] - self.origin[0]) / res - 0.5  # cell-centre coordinates
        v = (pts[:, 1] - self.origin[1]) / res - 0.5
        r2 = np.square(radius / res) * (1.0 + 1e-9)
        out_i, out_k = [], []
        for k in np.unique(reach):  # points by how far they reach
            group = np.flatnonzero(reach == k)
            side = np.arange(-k, k + 1)
            di, dj = np.repeat(side, len(side)), np.tile(side, len(side))
            # a point is at most half a cell from its nearest centre: offsets whose cells' centres
            # are farther than every radius of the group cannot pair
            gap = (np.square(np.maximum(np.abs(di) - 0.5, 0.0))
                   + np.square(np.maximum(np.abs(dj) - 0.5, 0.0)))
            near = gap <= r2[group].max()
            di, dj = di[near], dj[near]
            chunk = max(1, NEAR_CHUNK_CELLS // len(di))
            for lo in range(0, len(group), chunk):
                g = group[lo:lo + chunk]
                pi, pk = _near_pairs(index, u[g], v[g], r2[g], di, dj)
                out_i.append(g[pi])
                out_k.append(pk)
        return np.concatenate(out_i).astype(np.intp), np.concatenate(out_k).astype(np.intp)

    def exposed_squares(self) -> np.ndarray:
        """Return ``(K, 3)`` (cx, cy, half side) of the occupied cells with a free 4-neighbour."""

        def build():
            rows, cols = self._exposed_cells()
            sq = np.column_stack(
                [self.cell_centres(rows, cols), np.full(len(rows), 0.5 * self.resolution)]
            )
            sq.setflags(write=False)
            return sq

        return self._cached("squares", build)

    def square_tree(self):
        """Return a k-d tree (scipy) of the exposed squares' centres."""
        from scipy.spatial import cKDTree

        # (sliding-midpoint splits, boxes not shrunk: built in half the time of scipy's default
        # on a warehouse costmap's 40k squares, its queries as fast; every query is as exact)
        return self._cached("square_tree", lambda: cKDTree(
            self.exposed_squares()[:, :2], balanced_tree=False, compact_nodes=False))

    @property
    def has_lattice(self) -> bool:
        """Whether the clearance lattice is built (a map prepared, or planned on before)."""
        with self._lock:
            return "lattice" in self._cache

    def clearance_lattice(self) -> np.ndarray:
        """
        ``(2H + 1, 2W + 1)`` float32.

        Exact distance (m) from each point of the half-cell lattice (point ``(a, b)`` at ``origin +
        (b, a) * res / 2``) to the occupied squares, capped at :attr:`lattice_cap` (inf if none
        and uncapped).
        """

        def build():
            out = self._local_lattice()
            if out is None:
                out = _lattice(self.occupied, self.resolution, self.lattice_cap)
                self.lattice_points_built = out.size
            self._previous = None
            out.setflags(write=False)
            return out

        return self._cached("lattice", build)

    def _local_lattice(self):
        """Return the lattice updated from the previous map's where few cells changed, or None."""
        prev = self._previous
        if prev is None or prev.lattice_cap != self.lattice_cap:
            return None
        with prev._lock:
            old = prev._cache.get("lattice")
        if old is None:
            return None
        changed = self._changed_cells()
        if changed is None:
            return old  # (read-only: shared)
        if not np.isfinite(self.lattice_cap):
            return None
        h, w = self.occupied.shape
        k = int(np.ceil(self.lattice_cap / self.resolution)) + 1  # cells within the cap
        # the values to recompute: within the cap of a changed cell; the input of their
        # transform: every cell within the cap of those
        r0, r1, c0, c1 = grown(changed, k, (h, w))
        a0, a1, b0, b1 = grown((r0, r1, c0, c1), k, (h, w))
        if (a1 - a0) * (b1 - b0) > LOCAL_UPDATE_FRACTION * h * w:
            return None
        part = _lattice(self.occupied[a0:a1, b0:b1], self.resolution, self.lattice_cap)
        out = old.copy()
        out[2 * r0:2 * r1 + 1, 2 * c0:2 * c1 + 1] = part[2 * (r0 - a0):2 * (r1 - a0) + 1,
                                                         2 * (c0 - b0):2 * (c1 - b0) + 1]
        self.lattice_points_built = part.size
        return out

    def clearance_bounds(self, pts: np.ndarray):
        """
        Return bounds ``(P,)`` (m) of the distance from points ``(P, 2)`` to the occupied squares.

        The exact distance to the occupied squares at the nearest lattice point, minus / plus the
        distance to it (1-Lipschitz; points off the map are bounded from the lattice point nearest
        them).
        """
        lat, step = self.clearance_lattice(), 0.5 * self.resolution
        u = (pts[:, 0] - self.origin[0]) / step
        v = (pts[:, 1] - self.origin[1]) / step
        j = np.clip(np.rint(u), 0, lat.shape[1] - 1).astype(np.intp)
        i = np.clip(np.rint(v), 0, lat.shape[0] - 1).astype(np.intp)
        return lattice_node_bounds(lat[i, j], step * np.hypot(u - j, v - i), self.lattice_cap)

    def padded_occupied(self, reach: int) -> np.ndarray:
        """Return the occupied cells with ``reach`` free cells on every side (kept a reach)."""
        return self._cached(("padded_occupied", int(reach)),
                            lambda: np.pad(self.occupied, int(reach)))

    def near_clearance(self, pts: np.ndarray, reach: int = 2) -> np.ndarray:
        """
        Return the exact distance ``(P,)`` (m) from points ``(P, 2)`` to the occupied cells.

        Capped at ``reach`` cells (the cells searched: ``reach`` rows and columns around each
        point's own, :func:`near_cell_distance`); 0 inside an occupied cell. Needs no lattice.
        """
        u = (pts[:, 0] - self.origin[0]) / self.resolution
        v = (pts[:, 1] - self.origin[1]) / self.resolution
        d = near_cell_distance(self.occupied, u, v, reach, self.padded_occupied(reach))
        return np.minimum(d, reach) * self.resolution

    def centre_clearance(self) -> np.ndarray:
        """
        ``(H, W)`` float32.

        Exact distance (m) from each cell centre to the occupied squares, capped as the lattice.
        """
        return self.clearance_lattice()[1::2, 1::2]


#: :meth:`OccupancyMap.squares_near` searches the cells around a point up to this many away
NEAR_MAX_CELLS = 5
#: ... in chunks of points of about this many cells in all
NEAR_CHUNK_CELLS = 1 << 21


def _near_pairs(index, u, v, r2, di, dj):
    """Return the (point, square) pairs of :meth:`OccupancyMap.squares_near` over offsets."""
    h, w = index.shape
    i = np.rint(v).astype(np.intp)[:, None] + di[None, :]
    j = np.rint(u).astype(np.intp)[:, None] + dj[None, :]
    inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    k = np.where(inside, index.reshape(-1).take(np.where(inside, i * w + j, 0)), -1)
    d2 = np.square(i - v[:, None]) + np.square(j - u[:, None])
    pi, pk = np.nonzero((k >= 0) & (d2 <= r2[:, None]))
    return pi, k[pi, pk]


def near_cell_distance(occupied: np.ndarray, u: np.ndarray, v: np.ndarray, reach: int,
                       padded: np.ndarray | None = None):
    """
    Return the exact distance ``(P,)`` (cells) from points to the occupied cells near them.

    ``u``, ``v`` ``(P,)``: the points in cell units (cell ``(i, j)`` of ``occupied`` ``(H, W)``
    spans ``[j, j + 1) x [i, i + 1)``). The nearest of the occupied cells within ``reach`` rows
    and columns of each point's own: exact where the distance is at most ``reach`` (a cell
    farther away is more than ``reach`` from the point), else some value above it (inf when
    none is near). One array of ``(2 reach + 1)^2`` cells a point: no loop, no tree; the gaps
    to a cell's columns and rows are found once a point (``2 reach + 1`` each) and summed.
    ``padded``: ``occupied`` with ``p >= reach`` free cells on every side
    (:meth:`OccupancyMap.padded_occupied`), which saves the bounds tests.
    """
    _, _, d2 = _near_cells(occupied, u, v, reach, padded)
    return np.sqrt(d2.reshape(len(d2), -1).min(axis=1))


def near_cell_offset(occupied: np.ndarray, u: np.ndarray, v: np.ndarray, reach: int,
                     padded: np.ndarray | None = None):
    """
    Return ``(du, dv)`` ``(P,)`` (cells): each point less its nearest point on an occupied cell.

    The cells searched, ``u``, ``v``, ``reach`` and ``padded`` as :func:`near_cell_distance`:
    ``hypot(du, dv)`` is its distance where that is at most ``reach`` (the gradient of the
    distance is ``(du, dv)`` over it); 0 inside an occupied cell, and where none is near.
    """
    off_u, off_v, d2 = _near_cells(occupied, u, v, reach, padded)
    flat = d2.reshape(len(d2), -1)
    k = flat.argmin(axis=1)
    a, b = np.divmod(k, off_u.shape[1])
    rows = np.arange(len(u))
    near = np.isfinite(flat[rows, k])
    return np.where(near, off_u[rows, b], 0.0), np.where(near, off_v[rows, a], 0.0)


def _near_cells(occupied, u, v, reach, padded):
    """
    Return ``(off_u (P, s), off_v (P, s), d2 (P, s, s))`` of the ``s = 2 reach + 1`` cells around.

    ``off_u[p, c]``: point ``p`` less its nearest point on the ``c``-th column around its own
    cell (0 within it), ``off_v`` the same of rows; ``d2`` the squared distance to each of the
    ``s^2`` cells, inf where the cell is free (see :func:`near_cell_distance`).
    """
    h, w = occupied.shape
    side = np.arange(-reach, reach + 1)
    if padded is None:
        padded = np.pad(occupied, reach)
    p = (padded.shape[0] - h) // 2
    wp = padded.shape[1]
    # a point's own cell, kept within the padding (one farther off is more than reach away)
    i0 = np.clip(np.floor(v), reach - p - 0.0, h - 1 + p - reach).astype(np.intp)
    j0 = np.clip(np.floor(u), reach - p - 0.0, w - 1 + p - reach).astype(np.intp)
    i = i0[:, None] + side[None, :]  # (P, s) rows around each point
    j = j0[:, None] + side[None, :]
    off_v = v[:, None] - np.clip(v[:, None], i, i + 1)
    off_u = u[:, None] - np.clip(u[:, None], j, j + 1)
    d2 = np.square(off_v)[:, :, None] + np.square(off_u)[:, None, :]  # (P, s, s)
    cell = ((i + p) * wp)[:, :, None] + (j + p)[:, None, :]
    np.copyto(d2, np.inf, where=~padded.reshape(-1).take(cell))
    return off_u, off_v, d2


def lattice_node_bounds(D: np.ndarray, r: np.ndarray, cap: float):
    """
    Return bounds ``(lo, hi)`` (m) of the distance to the squares from points near lattice nodes.

    ``D`` ``(P,)`` the nodes' float32 lattice clearance, ``r`` ``(P,)`` each point's distance
    (m) to its node: 1-Lipschitz, ``D -+ r``, with the float32 rounding (LATTICE_ROUNDING) kept
    out, and no upper bound (inf) at a capped node ("at least the cap"). The one bound of the
    lattice: the objective's V == 0 and the map's :meth:`OccupancyMap.clearance_bounds` rest
    on it.
    """
    D = np.asarray(D, dtype=np.float64)
    lo = D * (1.0 - LATTICE_ROUNDING)
    lo -= r
    hi = D * (1.0 + LATTICE_ROUNDING)
    hi += r
    hi[D >= cap * (1.0 - LATTICE_ROUNDING)] = np.inf
    return lo, hi


def _exposed(occ: np.ndarray, box) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the rows and columns of the exposed squares of ``occ`` ``(H, W)`` within ``box``.

    ``box`` ``(r0, r1, c0, c1)``; an exposed square: an occupied cell with a free 4-neighbour
    inside the map (outside it there is nothing to face). Row by row.
    """
    r0, r1, c0, c1 = box
    pad = np.pad(occ, 1, constant_values=True)[r0:r1 + 2, c0:c1 + 2]
    free_nb = ~(pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:])
    rows, cols = np.nonzero(occ[r0:r1, c0:c1] & free_nb)
    return rows + r0, cols + c0


def _patched_exposed(occ: np.ndarray, prior, box) -> tuple[np.ndarray, np.ndarray]:
    """Return :func:`_exposed` of ``occ``: ``prior``'s (rows, cols) outside ``box``, anew in."""
    r0, r1, c0, c1 = box
    rows, cols = prior
    outside = (rows < r0) | (rows >= r1) | (cols < c0) | (cols >= c1)
    w = occ.shape[1]
    flat = np.concatenate([rows[outside] * w + cols[outside],
                           np.ravel_multi_index(_exposed(occ, box), occ.shape)])
    flat.sort()
    return np.divmod(flat, w)


def _lattice(occ: np.ndarray, resolution: float, cap: float) -> np.ndarray:
    """Return the clearance lattice ``(2H + 1, 2W + 1)`` float32 of cells ``occ``, capped."""
    h, w = occ.shape
    if not occ.any():
        return np.full((2 * h + 1, 2 * w + 1), cap, dtype=np.float32)
    lat = np.zeros((2 * h + 1, 2 * w + 1), dtype=bool)  # covered by an occupied square
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            lat[di:di + 2 * h:2, dj:dj + 2 * w:2] |= occ
    out = ndimage.distance_transform_edt(~lat, sampling=0.5 * resolution).astype(np.float32)
    np.minimum(out, np.float32(cap), out=out)
    return out


def grid_values(data) -> np.ndarray:
    """Return ``data`` as an ``(H, W)`` integer array of -1..100, or raise InvalidValueError."""
    try:
        grid = np.asarray(data)
    except (TypeError, ValueError):
        raise InvalidValueError(
            "data", type(data).__name__, "must be an (H, W) array of -1..100"
        ) from None
    if grid.ndim != 2 or grid.size == 0:
        raise InvalidValueError("data", f"shape {grid.shape}", "must be a non-empty (H, W) array")
    if not np.issubdtype(grid.dtype, np.integer):
        raise InvalidValueError("data", f"dtype {grid.dtype}", "must be integer occupancy -1..100")
    bad = (grid < -1) | (grid > 100)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InvalidValueError(f"data[{i}, {j}]", int(grid[i, j]), "occupancy must be -1..100")
    return grid


def grid_geometry(resolution, origin) -> tuple[float, tuple[float, float]]:
    """Return ``(resolution, (x, y))`` of a grid, validated (a rotated origin is refused)."""
    try:
        res = float(resolution)
    except (TypeError, ValueError):
        raise InvalidValueError("resolution", resolution, "is not a number") from None
    if not math.isfinite(res) or res <= 0:
        raise InvalidValueError("resolution", resolution, "must be finite and > 0")
    try:
        o = [float(v) for v in origin]
    except (TypeError, ValueError):
        raise InvalidValueError("origin", origin, "must be (x, y) or (x, y, yaw)") from None
    if len(o) not in (2, 3) or not all(math.isfinite(v) for v in o):
        raise InvalidValueError("origin", origin, "must be finite (x, y) or (x, y, yaw)")
    if len(o) == 3 and abs(o[2]) > 1e-9:
        raise InvalidValueError(
            "origin.yaw", o[2], "rotated maps are not supported (Nav2 ignores it too)"
        )
    return res, (o[0], o[1])


def _occupancy_mask(data, occupied_threshold, unknown_is_occupied) -> np.ndarray:
    grid = grid_values(data)
    thr = occupied_threshold
    if isinstance(thr, bool) or not isinstance(thr, (int, np.integer)) or not 0 <= thr <= 101:
        raise InvalidValueError("occupied_threshold", thr, "must be an integer 0..101")
    occ = grid >= int(thr)
    if unknown_is_occupied:
        occ |= grid < 0
    else:
        occ &= grid >= 0
    return occ


def map_from_grid(
    data,
    resolution,
    origin=(0.0, 0.0),
    *,
    occupied_threshold: int = 65,
    unknown_is_occupied: bool = True,
) -> OccupancyMap:
    """Return the :class:`OccupancyMap` of ``data`` ``(H, W)`` (see :func:`scene_from_grid`)."""
    res, o = grid_geometry(resolution, origin)
    return OccupancyMap(_occupancy_mask(data, occupied_threshold, unknown_is_occupied), res, o)


def scene_from_grid(
    data,
    resolution,
    origin=(0.0, 0.0),
    *,
    start,
    goal,
    occupied_threshold: int = 65,
    unknown_is_occupied: bool = True,
    obstacles=(),
    name: str = "",
) -> Scene:
    """
    Return a :class:`Scene` on an occupancy grid; ``plan(scene, margin=m)`` takes it.

    ``data`` ``(H, W)`` integers -1..100 (row 0 at ``y = origin[1]``, as
    nav_msgs/OccupancyGrid), ``resolution`` m per cell, ``origin`` (x, y[, yaw = 0]).
    A cell is an obstacle when its value is ``>= occupied_threshold`` (or -1 and
    ``unknown_is_occupied``). The map's extent is the scene's bounds; extra circles
    (``obstacles``) may be added.
    """
    grid = map_from_grid(
        data,
        resolution,
        origin,
        occupied_threshold=occupied_threshold,
        unknown_is_occupied=unknown_is_occupied,
    )
    return Scene(start, goal, obstacles, grid.bounds, name, grid=grid)


def load_map_file(path: str):
    """
    Read a map_server map (YAML + PGM/PNM): ``(data (H, W) int8, resolution, origin (x, y, yaw))``.

    Modes ``trinary`` (default), ``scale`` and ``raw`` as map_server reads them;
    ``negate``, ``occupied_thresh``, ``free_thresh``. Row 0 of ``data`` is the
    map's bottom edge (the image is flipped).
    """
    import yaml  # PyYAML comes with rclpy

    try:
        with open(path, "r", encoding="utf-8") as f:
            meta = yaml.safe_load(f)
    except OSError as e:
        raise InvalidValueError("map", path, f"cannot be read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise InvalidValueError("map", path, f"is not valid YAML: {e}") from None
    if not isinstance(meta, dict):
        raise InvalidValueError("map", path, "must be a YAML mapping")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise InvalidValueError(f"{os.path.basename(path)}: {key}", None, "is missing")
    mode = str(meta.get("mode", "trinary"))
    if mode not in ("trinary", "scale", "raw"):
        raise InvalidValueError("mode", mode, "must be trinary, scale or raw")
    image = os.path.join(os.path.dirname(os.path.abspath(path)), str(meta["image"]))
    pixels = _read_pnm(image)
    negate = bool(int(meta.get("negate", 0)))
    occ_t, free_t = float(meta.get("occupied_thresh", 0.65)), float(meta.get("free_thresh", 0.196))
    if mode == "raw":
        data = np.where(pixels > 100, -1, pixels).astype(np.int8)
    else:
        p = (pixels.astype(float) if negate else 255.0 - pixels) / 255.0
        data = np.full(p.shape, -1, dtype=np.int8)
        data[p > occ_t] = 100
        data[p < free_t] = 0
        if mode == "scale":
            mid = (p >= free_t) & (p <= occ_t)
            data[mid] = np.rint(99 * (p[mid] - free_t) / (occ_t - free_t)).astype(np.int8)
    origin = meta["origin"]
    return data[::-1].copy(), float(meta["resolution"]), tuple(float(v) for v in origin)


def _read_pnm(path: str) -> np.ndarray:
    """Grey image ``(rows, cols)`` uint8 of a binary PGM (P5) or ASCII PGM (P2) file."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise InvalidValueError("image", path, f"cannot be read: {e.strerror}") from None
    tokens, pos = [], 0
    while len(tokens) < 4:
        while pos < len(raw) and raw[pos:pos + 1].isspace():
            pos += 1
        if raw[pos:pos + 1] == b"#":
            pos = raw.index(b"\n", pos) + 1
            continue
        end = pos
        while end < len(raw) and not raw[end:end + 1].isspace():
            end += 1
        tokens.append(raw[pos:end])
        pos = end
    magic, w, h, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    if magic == b"P5":
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        img = np.frombuffer(raw, dtype=dtype, count=w * h, offset=pos + 1).reshape(h, w)
    elif magic == b"P2":
        img = np.array(raw[pos:].split()[: w * h], dtype=int).reshape(h, w)
    else:
        raise InvalidValueError("image", path, f"unsupported format {magic!r} (PGM P5 or P2)")
    if maxval != 255:
        img = np.rint(img.astype(float) * 255.0 / maxval)
    return img.astype(np.uint8)
