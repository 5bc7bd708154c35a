"""
The map's part of a :class:`~mpa_planner.core.objective.PathCost`'s violation V (certified).

A scene on an occupancy map has the map's occupied cells as exact squares. A sample's term uses
its distance to the squares' union: bounded from the map's exact clearance on its half-cell
lattice and computed exactly (the nearest squares, by the map's k-d tree) only where the bounds
leave it open (:class:`SquareTerms`).
"""

from __future__ import annotations

import numpy as np

from .grid import lattice_node_bounds, near_cell_distance, near_cell_offset

__all__ = ["SquareTerms"]

NEAREST_SQUARES = 8  # squares a point's exact distance looks at first (by their centres)
#: when every distance needed reaches at most this many cells, a point's exact distance is the
#: nearest of the occupied cells around its own ((2k + 1)^2 of them) instead of a k-d tree query
CELL_SEARCH_MAX = 2


class SquareTerms:
    """The exposed squares ``(S, 3)`` of ``scene``'s map, kept at ``margin`` (m, with slack)."""

    def __init__(self, scene, squares: np.ndarray, margin: float, centre):
        grid = scene.grid
        self.squares, self.centre = squares, centre
        self.h = squares[:, 2].copy()
        self.margin = margin
        # the map's exact clearance on its half-cell lattice (centred coordinates)
        self.lattice = grid.clearance_lattice()
        self.step = 0.5 * grid.resolution
        self.cap = grid.lattice_cap
        self.x0 = grid.origin[0] - centre[0]
        self.y0 = grid.origin[1] - centre[1]
        self.inv_s2 = 1.0 / (0.5 * grid.resolution + margin) ** 2
        self.tree = grid.square_tree()
        self.occupied = grid.occupied
        self.grid = grid
        self.res = grid.resolution

    def terms(self, z, ll, e, ms, n, m):
        """
        Per-agent V ``(n,)`` and middle point inside ``(n,)`` of the map's squares.

        A sample keeps the margin ``mm`` along its chords, and the curve within ``e`` of
        them, when its distance to the squares' union is at least
        ``T = sqrt((mm + e)^2 + l^2)``: along a chord the squared distance to a union of
        convex sets drops at most by ``l^2`` below its smaller end value, as it does to a
        point. Its term is ``max(T^2 - d^2, 0) / (h + mm)^2``, ``d`` that distance: bounded
        from the map's exact clearance at the nearest lattice point (or, where that
        leaves it open, the four around the sample; 1-Lipschitz); a sample whose lower bound
        reaches ``T`` keeps it, one whose upper
        bound ``d`` stays below ``T`` does not (``d`` is used), and for the others ``d`` is
        computed exactly (the nearest square, by pairs). Middle points within ``mm`` are inside.
        ``z`` ``(M n + N n,)`` centred (samples, then middle points), ``ll`` ``(M, n)`` squared
        longer half chords, ``e`` ``(n,)`` the curve's deviation bound.
        """
        mm = self.margin
        need = np.empty(len(z))  # T for samples, mm for knots
        t = need[:ms].reshape(m, n)
        np.add(ll, ((mm + e) ** 2)[None, :], out=t)
        np.sqrt(t, out=t)
        need[ms:] = mm
        d = self.distances(z, need)
        inside = np.zeros(n, dtype=bool)
        inside[np.flatnonzero(d[ms:] < mm) % n] = True
        bad = np.flatnonzero(d[:ms] < need[:ms])
        return np.bincount(bad % n, weights=self._excess(d, need, bad), minlength=n), inside

    def stacked_terms(self, z, need, owner, sample, count):
        """
        Per-owner V ``(count,)`` and middle point inside ``(count,)`` of points of many costs.

        The terms of :meth:`terms` for points ``z`` ``(P,)`` (centred) gathered from several
        costs (a stack of windows, :mod:`~mpa_planner.core.window_stack`): ``need`` ``(P,)``
        each sample's ``T`` (the margin at a middle point), ``owner`` ``(P,)`` the agent (of all
        costs) each point belongs to, ``sample`` ``(P,)`` bool, True at samples.
        """
        d = self.distances(z, need)
        inside = np.zeros(count, dtype=bool)
        inside[owner[~sample & (d < self.margin)]] = True
        bad = np.flatnonzero(sample & (d < need))
        return np.bincount(owner.take(bad), weights=self._excess(d, need, bad),
                           minlength=count), inside

    def _excess(self, d, need, bad):
        """Return the terms ``(len(bad),)`` of samples ``bad``: ``(T^2 - d^2) / (h + mm)^2``."""
        return (np.square(need.take(bad)) - np.square(np.maximum(d.take(bad), 0.0))) * self.inv_s2

    def distances(self, z, need):
        """
        Return the distance ``(P,)`` from points ``z`` (centred) to the squares' union, or a bound.

        Exact where the lattice bounds straddle ``need`` ``(P,)``; elsewhere the lattice's
        upper bound (below ``need``) or a value at least ``need``.
        """
        lo, d = self._lattice_bounds(z, need)
        amb = np.flatnonzero((lo < need) & (d >= need))  # only these need the squares
        if len(amb):
            za, na = z.take(amb), need.take(amb)
            reach = int(np.ceil(float(na.max()) / self.res))
            d[amb] = (self._cell_distance(za, reach) if reach <= CELL_SEARCH_MAX
                      else self._distance(za, na))
        return d

    def _distance(self, z, need):
        """
        Return the exact distance ``(P,)`` from points ``z`` (centred) to the exposed squares.

        Exact where it is below ``need`` (else some value >= ``need``): the :data:`NEAREST_SQUARES`
        squares with the nearest centres (k-d tree of the map), and all squares near the few points
        whose list is full.
        """
        tree, sq = self.tree, self.squares
        h = self.h
        hmax = float(h.max())
        xy = np.column_stack([z.real + self.centre[0], z.imag + self.centre[1]])
        dist, idx = tree.query(
            xy, k=NEAREST_SQUARES, distance_upper_bound=float(need.max()) + np.sqrt(2.0) * hmax
        )
        valid = idx < len(sq)
        j = np.where(valid, idx, 0)
        dx = np.maximum(np.abs(xy[:, :1] - sq[j, 0]) - h[j], 0.0)
        dy = np.maximum(np.abs(xy[:, 1:] - sq[j, 1]) - h[j], 0.0)
        box = np.where(valid, np.hypot(dx, dy), np.inf)
        out = box.min(axis=1)
        # a full list may have left out the nearest square: within the bound, every centre counts
        full = np.flatnonzero(valid[:, -1] & (dist[:, -1] <= out + np.sqrt(2.0) * hmax))
        if len(full):
            lists = tree.query_ball_point(xy[full], need.take(full) + np.sqrt(2.0) * hmax)
            for row, members in zip(full, lists):
                if members:
                    m = np.asarray(members)
                    ddx = np.maximum(np.abs(xy[row, 0] - sq[m, 0]) - h[m], 0.0)
                    ddy = np.maximum(np.abs(xy[row, 1] - sq[m, 1]) - h[m], 0.0)
                    out[row] = min(out[row], float(np.hypot(ddx, ddy).min()))
        return out

    def _cell_distance(self, z, reach: int):
        """
        Return the exact distance ``(P,)`` from points ``z`` (centred) to the occupied cells.

        Exact where it is at most ``reach`` cells (else some value above that; 0 inside an
        occupied cell): :func:`~mpa_planner.core.grid.near_cell_distance`.
        """
        res = self.res
        d = near_cell_distance(self.occupied, (z.real - self.x0) / res, (z.imag - self.y0) / res,
                               reach, self.grid.padded_occupied(reach))
        d *= res
        return d

    def offsets(self, z, reach: int):
        """
        Return each point ``z`` ``(P,)`` (centred) less its nearest point on the squares, complex.

        ``d grad d`` of the distance ``d`` to the squares' union (m), where ``d`` is at most
        ``reach`` cells (:func:`~mpa_planner.core.grid.near_cell_offset`); 0 inside a square.
        """
        res = self.res
        du, dv = near_cell_offset(self.occupied, (z.real - self.x0) / res,
                                  (z.imag - self.y0) / res, reach,
                                  self.grid.padded_occupied(reach))
        return (du + 1j * dv) * res

    def _lattice_bounds(self, z, need):
        """
        Return lower and upper bounds ``(P,)`` of the distance from points ``z`` to the squares.

        ``z`` centred, complex; :func:`~mpa_planner.core.grid.lattice_node_bounds` of the
        nearest lattice point, and for the points whose bounds straddle ``need`` of the 4
        around them.
        """
        lat, step = self.lattice, self.step
        u = z.real - self.x0
        u /= step
        v = z.imag - self.y0
        v /= step
        w = lat.shape[1]
        j = np.clip(np.rint(u), 0, w - 1).astype(np.intp)
        i = np.clip(np.rint(v), 0, lat.shape[0] - 1).astype(np.intp)
        flat = lat.ravel()
        r = np.hypot(u - j, v - i)
        r *= step
        lo, hi = lattice_node_bounds(flat.take(i * w + j), r, self.cap)
        # a point off the map: the curve leaves the bounds, which the bounds term charges already;
        # counted as a violation here too rather than looked up
        off = r > step
        hi[off] = 0.0
        amb = np.flatnonzero((lo < need) & (hi >= need))
        if len(amb):
            ua, va = u.take(amb), v.take(amb)
            ja = np.clip(np.floor(ua), 0, w - 2).astype(np.intp)
            ia = np.clip(np.floor(va), 0, lat.shape[0] - 2).astype(np.intp)
            fu, fv = ua - ja, va - ia
            base = ia * w + ja
            la, ha = lo.take(amb), hi.take(amb)
            for di, dj in ((0, 0), (0, 1), (1, 0), (1, 1)):
                lk, hk = lattice_node_bounds(flat.take(base + (di * w + dj)),
                                             step * np.hypot(fu - dj, fv - di), self.cap)
                np.maximum(la, lk, out=la)
                np.minimum(ha, hk, out=ha)
            lo[amb], hi[amb] = la, ha
        return lo, hi
