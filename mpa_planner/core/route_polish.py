"""
From a chain of grid cells to a route: knight steps made safe, then line-of-sight shortcuts.

Both keep the margin: a knight step that comes closer than the margin is split into its side
steps (:func:`safe_steps`); a shortcut is taken only where the exact segment test (a
:class:`~mpa_planner.core.route.SegmentChecker`) says it keeps the margin, and on a cost-aware
route only where it is no dearer than the steps it replaces (:func:`shortcut`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["safe_steps", "shortcut"]

#: gallop jumps of a shortcut judged by the lattice in one batch (2, 4, 8 points; then 16, 32, 64)
GALLOP_BATCH = 3
#: points between the last jump taken and the first refused judged in one batch (the search that
#: follows the gallop: about log(gap) / log(SEARCH_BATCH + 1) batches)
SEARCH_BATCH = 7
#: a time-limited shortcut asks its clock after every SHORTCUT_CLOCK_EVERY points it keeps
SHORTCUT_CLOCK_EVERY = 16
#: jumps of up to this many points are judged for many starting points at once
#: (:class:`_ShortJumps`): in a maze most jumps taken are this short, and one batch of them costs
#: less than a call a kept point
SHORT_JUMPS = 8
#: ... for chunks of this many points a call (about 150 samples a point), once the walk's last
#: jump was that short (on open maps the walk jumps farther and asks jump by jump)
SHORT_JUMPS_CHUNK = 64


def safe_steps(grid, clearance, checker, margin: float, rows: np.ndarray, cols: np.ndarray):
    """
    Return the chain ``rows``, ``cols`` with every knight step closer than the margin split up.

    A knight step ``(1, 2)`` that comes closer than the margin to an obstacle is replaced by its
    three side steps (which keep it: they join cells whose centres do). A knight step is safe
    without a test when its ends keep ``sqrt(m^2 + 5/4 res^2)`` (along a segment the squared
    distance to a union of convex sets drops at most by the squared half length below its
    smaller end value). ``clearance`` ``(H, W)``: the cells' centre clearance (m); ``checker``
    the exact segment test.
    """
    res, m = grid.resolution, margin
    di, dj = np.diff(rows), np.diff(cols)
    knight = np.flatnonzero(np.abs(di) + np.abs(dj) == 3)
    if not len(knight):
        return rows, cols
    ends = np.minimum(
        clearance[rows[knight], cols[knight]],
        clearance[rows[knight + 1], cols[knight + 1]],
    )
    doubt = knight[ends * ends < m * m + 1.25 * res * res]
    bad = []
    for k in doubt:
        p, q = grid.cell_centres(rows[k:k + 2], cols[k:k + 2])
        if checker.clearance(p, q, m) < m:
            bad.append(k)
    if not bad:
        return rows, cols
    out_r, out_c = [rows[:1]], [cols[:1]]
    for k in range(len(rows) - 1):
        r0, c0, r1, c1 = rows[k], cols[k], rows[k + 1], cols[k + 1]
        if k in bad:
            sr, sc = np.sign(r1 - r0), np.sign(c1 - c0)
            if abs(c1 - c0) == 2:  # side, up, side
                out_r.append(np.array([r0, r1, r1]))
                out_c.append(np.array([c0 + sc, c0 + sc, c1]))
            else:  # up, side, up
                out_r.append(np.array([r0 + sr, r0 + sr, r1]))
                out_c.append(np.array([c0, c1, c1]))
        else:
            out_r.append(np.array([r1]))
            out_c.append(np.array([c1]))
    return np.concatenate(out_r), np.concatenate(out_c)


def _segment_costs(costs, cost_weight: float, resolution: float, a, bs) -> np.ndarray:
    """
    ``integral of (1 + w f^2) ds`` (m) along each segment ``a``-``bs[k]`` ``(K, 2)``: ``(K,)``.

    ``a`` ``(2,)``, or one start a segment ``(K, 2)``.

    ``f^2``: the CostField's integrand (:meth:`~mpa_planner.core.costfield.CostField.at`).

    Trapezoids of half-cell steps (the ends included), every segment sampled in one call.
    """
    a = np.broadcast_to(a, bs.shape)
    d = bs - a
    lengths = np.hypot(d[:, 0], d[:, 1])
    ns = np.maximum(2, np.ceil(2.0 * lengths / resolution).astype(np.intp) + 1)
    starts = np.concatenate([[0], np.cumsum(ns)[:-1]])
    seg = np.repeat(np.arange(len(bs)), ns)
    t = (np.arange(ns.sum()) - starts[seg]) / (ns - 1)[seg]
    g = 1.0 + cost_weight * costs.at(a[seg, 0] + t * d[seg, 0], a[seg, 1] + t * d[seg, 1])
    ends = g[starts] + g[starts + ns - 1]
    return lengths * (np.add.reduceat(g, starts) - 0.5 * ends) / (ns - 1)


def shortcut(pts: np.ndarray, checker, margin: float, costs=None, cost_weight: float = 0.0,
             resolution: float = 1.0, expired=None) -> np.ndarray:
    """
    Return the chain ``pts`` ``(K, 2)`` shortened by line of sight (``checker``: exact tests).

    From each kept point, jump to the farthest later point it sees, or else the next one (a
    grid step, which keeps the margin): jumps of 2, 4, 8... points while they are taken, then
    a search below the first that is not, SEARCH_BATCH points at a time; each jump judged by
    the map's lattice bounds and, where they leave it open, an exact segment test. The tests
    are of segments about as long as the jump (work grows with the route, not with the
    map's span). With ``cost_weight`` a jump is taken only if it is no dearer, by ``costs``
    (a CostField sampled every half cell of ``resolution``), than the steps it replaces.
    ``expired``: a clock (``() -> bool``, asked every SHORTCUT_CLOCK_EVERY kept points); once it
    says so the rest of the chain is kept as it is (its grid steps keep the margin).
    While the walk's jumps are short (at most SHORT_JUMPS points), the jumps of 2..SHORT_JUMPS
    points are judged SHORT_JUMPS_CHUNK starting points at a time (:class:`_ShortJumps`, the
    same verdicts): on a maze with 1-cell corridors, ~30 calls instead of ~3,000.
    """
    out = [pts[0]]
    i, n = 0, len(pts)
    m = margin
    if cost_weight > 0:  # the chain's cost up to each point (trapezoids of its steps)
        g = 1.0 + cost_weight * costs.at(pts[:, 0].copy(), pts[:, 1].copy())
        steps = np.hypot(*np.diff(pts, axis=0).T) * 0.5 * (g[:-1] + g[1:])
        upto = np.concatenate([[0.0], np.cumsum(steps)])

    def cheap_enough(i, js):  # (len(js),) bool: no dearer than the steps they replace
        # (i: one start, or one a jump)
        if cost_weight > 0:
            dear = _segment_costs(costs, cost_weight, resolution, pts[i], pts[js])
            return dear <= (upto[js] - upto[i]) * (1 + 1e-9)
        return np.ones(len(js), dtype=bool)

    short = _ShortJumps(pts, checker, m, cheap_enough)
    last = [SHORT_JUMPS + 1]  # the walk's last jump (points)

    def first_refused(i, js):
        """Index in ``js`` (ascending) of the first jump from ``i`` not taken, or len(js)."""
        got = None
        if js[-1] - i <= SHORT_JUMPS and (short.covers(i) or last[0] <= SHORT_JUMPS):
            got = short.at(i)
        if got is not None:
            verdicts, cheap = got[0][js - i], got[1][js - i]
        else:
            verdicts = checker.lattice_verdicts(pts[i], pts[js], m)
            if verdicts is not None:
                refused = np.flatnonzero(verdicts == 0)
                if len(refused):  # the jumps after the lattice's first refusal are not asked
                    js, verdicts = js[:refused[0] + 1], verdicts[:refused[0] + 1]
            cheap = cheap_enough(i, js)  # (the batch's costs in one call)
        for k, j in enumerate(js):
            verdict = -1 if verdicts is None else int(verdicts[k])
            if verdict == 0 or not cheap[k] or (
                    verdict < 0 and checker.clearance(pts[i], pts[j], m) < m):
                return k
        return len(js)

    while i < n - 1:
        if expired is not None and len(out) % SHORTCUT_CLOCK_EVERY == 0 and expired():
            out.extend(pts[i + 1:])
            break
        lo, hi = i + 1, None  # lo is always seen (a grid step)
        # galloping: jumps of 2, 4, 8... points (and the rest of the chain) until one is not
        # taken, judged GALLOP_BATCH at a time, in order (the first refusal counts)
        jumps = [i + k for k in 2 ** np.arange(1, max(int(np.log2(max(n - 1 - i, 1))), 1) + 1)
                 if i + k < n - 1]
        if lo < n - 1:
            jumps.append(n - 1)
        for b0 in range(0, len(jumps), GALLOP_BATCH):
            batch = np.array(jumps[b0:b0 + GALLOP_BATCH])
            k = first_refused(i, batch)
            if k > 0:
                lo = int(batch[k - 1])
            if k < len(batch):
                hi = int(batch[k])
                break
        while hi is not None and hi - lo > 1:  # then a search below the refusal, SEARCH_BATCH
            # points between at a time (the first refusal among them is the new bound)
            mids = np.unique(np.linspace(lo, hi, SEARCH_BATCH + 2).round().astype(np.intp))
            mids = mids[(mids > lo) & (mids < hi)]
            k = first_refused(i, mids)
            if k > 0:
                lo = int(mids[k - 1])
            if k < len(mids):
                hi = int(mids[k])
        out.append(pts[lo])
        last[0] = lo - i
        i = lo
    return np.array(out)


class _ShortJumps:
    """
    Verdicts of the jumps of 2..SHORT_JUMPS points from SHORT_JUMPS_CHUNK points at once.

    :meth:`at` ``(i)`` -> ``(verdicts, cheap)`` ``(SHORT_JUMPS + 1,)``: of the jump ``i -> i + k``
    (``i + k < n``), the lattice's verdict (as :meth:`~.route.SegmentChecker.lattice_verdicts`:
    1, 0, -1 open) and ``cheap_enough(starts, ends)`` (the shortcut's cost test); None when the
    checker has no lattice verdicts. Computed a chunk of points at a time, from the first point
    asked beyond the last chunk (the walk asks in order).
    """

    def __init__(self, pts, checker, margin: float, cheap_enough):
        self.pts, self.checker, self.margin = pts, checker, margin
        self.cheap_enough = cheap_enough
        self.lo = self.hi = 0
        self.verdicts = self.cheap = None
        self.usable = True

    def covers(self, i: int) -> bool:
        return self.lo <= i < self.hi

    def at(self, i: int):
        if not self.covers(i) and not self._fill(i):
            return None
        return self.verdicts[i - self.lo], self.cheap[i - self.lo]

    def _fill(self, i0: int) -> bool:
        if not self.usable:
            return False
        pts, top = self.pts, SHORT_JUMPS
        n = len(pts)
        hi = min(n, i0 + SHORT_JUMPS_CHUNK)
        i, k = np.divmod(np.arange((hi - i0) * (top - 1)), top - 1)
        i += i0
        k += 2
        keep = i + k < n
        i, k = i[keep], k[keep]
        verdicts = np.zeros((hi - i0, top + 1), dtype=np.int8)
        cheap = np.ones((hi - i0, top + 1), dtype=bool)
        if len(i):
            v = self.checker.lattice_verdicts(pts[i], pts[i + k], self.margin)
            if v is None:
                self.usable = False
                return False
            verdicts[i - i0, k] = v
            cheap[i - i0, k] = self.cheap_enough(i, i + k)
        self.lo, self.hi, self.verdicts, self.cheap = i0, hi, verdicts, cheap
        return True
