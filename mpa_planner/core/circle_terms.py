"""
The circles' part of a :class:`~mpa_planner.core.objective.PathCost`'s violation V.

Two back-ends with the same values: :class:`DenseCircles` (few circles: one product gives every
(circle, query, agent) term in the cost's buffer, a second sums them) and :class:`PairedCircles`
(many circles, or a map: :class:`PairIndex`, a hierarchy of
:class:`~mpa_planner.core.spatial.ObstacleGrid`, supplies the pairs near each sample).
"""

from __future__ import annotations

import numpy as np

from .spatial import ObstacleGrid

__all__ = ["Circles", "DenseCircles", "PairedCircles", "PairIndex"]

# finest grid cell = PAD_FACTOR x the straight chord length (span / (M - 1)), measured best
PAD_FACTOR = 1.0
LEVEL_RATIO = 2.0  # pad ratio of consecutive grids in the hierarchy, measured best
PAD_FLOOR = 0.005  # finest pad at least this fraction of the bounds diagonal
CELL_RATIO = 1.0  # grid cell edge / pad
# reaches above the pad REACH_CAP_LEVELS below the top (scene-wide) one are charged, not paired
REACH_CAP_LEVELS = 2


class Circles:
    """
    The circles ``obs`` ``(K, 3)`` in centred coordinates (``centre`` ``(2,)``), radii as used.

    Radii inflated by ``margin`` (and, certified, by ``slack``, so rounding never breaks the
    proof); ``r_min`` the smallest.
    """

    def __init__(self, obs: np.ndarray, centre, margin: float, certified: bool, slack: float):
        self.count = len(obs)
        self.ox = obs[:, 0] - centre[0]
        self.oy = obs[:, 1] - centre[1]
        self.r = obs[:, 2] + margin
        if certified:
            self.r += slack
        self.r_min = float(self.r.min()) if len(obs) else 0.0
        self.half_inv_r_min = 0.5 / self.r_min if len(obs) else 0.0
        self.oz = self.ox + 1j * self.oy


class DenseCircles:
    """
    Every (circle, query, agent) term at once in the cost's buffer, and the weights that sum it.

    Rows of the product, one per circle. Certified: ``[-1, (r^2 - |o|^2), 2r, 2ox, 2oy] / r^2``
    applied to ``[|q|^2 - l^2, 1, e', qx, qy]`` gives ``(r^2 + 2 r e' + l^2 - |q - o|^2) / r^2``,
    positive where the term violates; at a middle point (``e' = l = 0``) positive where it lies
    inside. Paper: ``[1, |o|^2, -2ox, -2oy] / r^2`` applied to ``[|q|^2, 1, qx, qy]`` gives
    ``|q - o|^2 / r^2``. ``sum`` ``(2, rows)`` sums the tail ``[box excursions | terms | 1]`` of
    the buffer (see :class:`~mpa_planner.core.cost_layout.Workspace`): row 0 gives V, row 1 the
    middle points' terms (> 0 where one is inside). Certified terms are ``max(value, 0)``; paper
    terms ``min(d / r, 1)``, whose ``1 - term`` is summed as ``count - sum`` (exact 0 when every
    term is 1, else within ``count * eps``). ``count`` 0 (the paired back-end) sums only the
    box rows.
    """

    def __init__(self, circles: Circles, layout, m: int, certified: bool, count: int):
        ox, oy, r = circles.ox, circles.oy, circles.r
        r2 = r * r
        oo = ox * ox + oy * oy
        if certified:
            rows = np.column_stack([-np.ones_like(r), r2 - oo, 2 * r, 2 * ox, 2 * oy])
        else:
            rows = np.column_stack([np.ones_like(r), oo, -2 * ox, -2 * oy])
        self.rows = np.ascontiguousarray(rows / r2[:, None])
        self.certified, self.count = certified, count
        nq = layout.num_queries
        k = count
        nb = layout.rows - layout.summed  # box rows ahead of P
        terms = np.zeros((k, nq))
        terms[:, :m] = 1.0
        knots = np.zeros((k, nq))
        knots[:, m:] = 1.0
        self.sum = np.zeros((2, nb + k * nq + 1))
        if certified:  # terms max(value, 0)
            self.sum[0, :nb] = 1.0
            self.sum[0, nb:-1] = terms.ravel()
            self.sum[1, nb:-1] = knots.ravel()
        else:  # terms min(d / r, 1): sum 1 - term
            self.sum[0, nb:-1] = -terms.ravel()
            self.sum[0, -1] = k * m
            self.sum[1, nb:-1] = -knots.ravel()
            self.sum[1, -1] = k * (nq - m)

    def terms(self, w):
        """Return ``(V (n,), a middle point inside (n,))`` from the workspace ``w``, filled."""
        np.matmul(self.rows, w.aq, out=w.P)  # (K, Q n)
        if self.certified:
            np.maximum(w.Z, 0.0, out=w.Z)  # box excursions and terms
        else:
            np.clip(w.P, 0.0, 1.0, out=w.P)  # (d / r)^2, rounding kept >= 0
            np.sqrt(w.P, out=w.P)  # min(d / r, 1)
        s = self.sum @ w.Z  # (2, n): V, inside
        return s[0], s[1] > 0.0


class PairedCircles:
    """The circles' terms by (point, circle) pairs near each point (:class:`PairIndex`)."""

    def __init__(self, circles: Circles, m: int, certified: bool, span: float, diag: float):
        self.circles, self.m, self.certified = circles, m, certified
        pad = max(PAD_FACTOR * span / (m - 1), PAD_FLOOR * diag, 1e-6)
        self.index = PairIndex(circles.oz, circles.r, pad, diag)

    def terms(self, z, ll, dev, ms, n):
        """Per-agent V ``(n,)`` and middle point inside ``(n,)`` of the circles, by pairs."""
        m = self.m
        reach = np.zeros(len(z))
        if self.certified:
            # a sample's term can be > 0 only within r + reach of a centre:
            # sqrt(r^2 + 2 r e' + l^2) - r, largest for the smallest radius
            rm = self.circles.r_min
            t = reach[:ms].reshape(m, n)
            np.add(ll, rm * rm + 2.0 * rm * dev, out=t)
            np.sqrt(t, out=t)
            t -= rm
        pid, k, d2, over = self.index.near(z, reach)
        r = self.circles.r[k]
        r2 = r * r
        knot = pid >= ms
        inside = np.zeros(n, dtype=bool)
        inside[pid[knot & (d2 < r2)] % n] = True  # middle point strictly within r
        s = np.flatnonzero(~knot)
        pid, k, d2, r, r2 = pid.take(s), k.take(s), d2.take(s), r.take(s), r2.take(s)
        a = pid % n
        if self.certified:
            v = r * dev.take(a)
            v *= 2.0
            v += r2
            v += ll.ravel().take(pid)
            v -= d2
            v /= r2
        else:
            v = 1.0 - np.sqrt(d2) / r
        np.maximum(v, 0.0, out=v)
        return (
            np.bincount(a, weights=v, minlength=n) + self.index.over_terms(over, reach, n),
            inside,
        )


class PairIndex:
    """
    A hierarchy of :class:`~mpa_planner.core.spatial.ObstacleGrid` over discs.

    Discs ``(centres, radii)`` in centred coordinates; it gives the (point, disc) pairs near a set
    of points, each once.
    """

    def __init__(self, centres: np.ndarray, radii: np.ndarray, pad: float, diag: float):
        self.centres, self.radii = centres, radii
        self.r_max = float(radii.max())
        self.pad = pad
        self._grids = [ObstacleGrid(centres, radii, pad=pad, cell=CELL_RATIO * pad)]
        # pads of the grid hierarchy, up to one that spans the whole scene and its obstacles
        extent = diag + 2.0 * self.r_max + float(np.max(np.abs(np.r_[centres.real, centres.imag])))
        levels = 1 + max(0, int(np.ceil(np.log(extent / pad) / np.log(LEVEL_RATIO))))
        self._pads = pad * LEVEL_RATIO ** np.arange(levels)
        # reaches beyond a quarter of the whole extent are not paired but charged (over_terms)
        self._top = max(0, levels - 1 - REACH_CAP_LEVELS)
        self.reach_cap = float(self._pads[self._top])

    def _level(self, k: int) -> ObstacleGrid:
        """
        Grid ``k`` of the hierarchy.

        Pad and cell ``LEVEL_RATIO^k`` times level 0's, built on first use.
        """
        while len(self._grids) <= k:
            pad = self.pad * LEVEL_RATIO ** len(self._grids)
            self._grids.append(
                ObstacleGrid(self.centres, self.radii, pad=pad, cell=CELL_RATIO * pad)
            )
        return self._grids[k]

    def near(self, z, reach):
        """
        Pairs ``(point, disc, |p - o|^2)`` for flat points ``z`` ``(P,)`` complex, each pair once.

        All with ``|p - o| < r + reach``, and some more (the filter uses the largest ``r``); and
        the points whose reach is beyond :attr:`reach_cap` (not paired: the caller charges them).

        A point looks in its own cell of the finest grid whose pad covers its
        reach (grids of growing pads, :data:`LEVEL_RATIO` apart).
        """
        over = np.zeros(0, dtype=np.intp)
        if not len(reach) or reach.max() <= self.pad:
            found = [self._grids[0].pairs(z.real, z.imag)]
        else:
            level = np.searchsorted(self._pads, reach)  # first pad >= reach
            top = int(level.max())
            found = []
            order = np.argsort(level, kind="stable")
            bounds = np.searchsorted(level[order], np.arange(top + 2))
            for k in range(top + 1):
                sel = order[bounds[k]:bounds[k + 1]]
                if not len(sel):
                    continue
                if k <= self._top:
                    zs = z.take(sel)
                    pid, kk = self._level(k).pairs(zs.real, zs.imag)
                    found.append((sel[pid], kk))
                else:
                    over = np.concatenate([over, sel])
            if not found:
                found = [(np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp))]
        pid, k = found[0] if len(found) == 1 else (np.concatenate(f) for f in zip(*found))
        w = z.take(pid)
        w -= self.centres.take(k)
        d2 = w.real * w.real
        d2 += w.imag * w.imag
        lim = self.r_max + reach  # one bound a point, for every radius
        lim *= lim
        hit = np.flatnonzero(d2 < lim.take(pid))
        return pid.take(hit), k.take(hit), d2.take(hit), over

    def over_terms(self, over, reach, n):
        """
        Per-agent charge ``(n,)`` of the points beyond the cap.

        ``1 + reach / cap`` each (> 0, so ``V = 0`` still proves clearance; such a curve swings
        wider than a quarter of the scene between two samples).
        """
        if not len(over):
            return 0.0
        return np.bincount(over % n, weights=1.0 + reach.take(over) / self.reach_cap, minlength=n)
