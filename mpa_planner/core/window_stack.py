"""
Several windows' sub-problems evaluated as one: a stack of independent costs.

The windows of one colour (every other window of a sweep, :mod:`~mpa_planner.core.windows`)
move disjoint middle points and none of them is another's context, so they can be optimised
side by side. One evaluation of a window's few candidates costs mostly its fixed overhead
(~0.15 ms against ~10 us a candidate, measured on a 24-variable window of a 512 x 512 maze);
:class:`WindowStack` maps every window's candidates through its own spline and evaluates all
their points against the map in one call
(:meth:`~mpa_planner.core.square_terms.SquareTerms.stacked_terms`). The values are those each
window's cost gives alone.

Each window's linear maps (samples, half chords, curvatures at the knots and the Bezier control
points' excursions, :func:`~mpa_planner.core.cost_layout.linear_maps`) are folded with its pinned
points into one matrix of its free entries and a constant column, and the windows' matrices are
padded to the stack's largest (zero rows and columns) and stacked: one batched product maps every
window's candidates, and padded rows are left out of the squares' terms.

The optimisers see one problem of ``S`` populations (MPA's ``num_populations`` with
``independent=True``, the refinement's starts): rows ``s k .. (s + 1) k - 1`` of a call belong to
window ``s``. Windows have 2-24 free variables; the stack pads them to the largest, and the
padding is ignored.

:meth:`WindowStack.gradient` gives the refinement a descent direction for each window: the
same maps applied backwards to the length's exact gradient and to the squares' terms' (each
violating sample pushed away from its nearest occupied cell).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .square_terms import CELL_SEARCH_MAX

__all__ = ["WindowStack"]


class _Rows(NamedTuple):
    """The rows of a stack's maps (slices): query points, half chords, curvatures, box."""

    qx: slice
    qy: slice
    hx: slice
    hy: slice
    cx: slice
    cy: slice
    box: slice


class WindowStack:
    """
    ``fun(X (S k, d)) -> (S k,)``: rows ``s k .. s k + k - 1`` evaluated by ``subs[s]``.

    ``subs``: :class:`~mpa_planner.core.windows.Pinned` costs of one map, their free entries
    ``d_s <= d``; ``lower``, ``upper`` ``(d,)`` (the workspace box, x and y alternating).
    :attr:`stacked`: evaluated together (certified costs of one map without circles, one
    margin, one centre); else window by window.
    """

    def __init__(self, subs):
        self.subs = list(subs)
        if not self.subs:
            raise ValueError("a WindowStack needs at least one cost")
        self.dims = [s.dim for s in self.subs]
        widest = int(np.argmax(self.dims))
        self.dim = self.dims[widest]
        self.lower = np.array(self.subs[widest].lower, float)
        self.upper = np.array(self.subs[widest].upper, float)
        costs = [s.cost for s in self.subs]
        first = costs[0]
        self._squares = first._squares
        self.stacked = all(
            c.stackable and c._squares is not None and c._squares.margin == first._squares.margin
            and c.scene.grid is first.scene.grid and np.array_equal(c._centre, first._centre)
            and (c.costs is None) == (first.costs is None) for c in costs)
        self._points = {}  # (rows per window, windows) -> their maps and gathered points
        if self.stacked:
            self._build_maps(costs)

    def __len__(self) -> int:
        return len(self.subs)

    def pad(self, xs) -> np.ndarray:
        """Return the free entries ``xs`` (one ``(d_s,)`` a window) as ``(S, d)``, zero-padded."""
        out = np.zeros((len(self.subs), self.dim))
        for s, x in enumerate(xs):
            out[s, :self.dims[s]] = x
        return out

    def unpad(self, X) -> list:
        """Return each window's free entries ``(d_s,)`` of ``X`` ``(S, d)``."""
        return [np.asarray(X[s, :d], float).copy() for s, d in enumerate(self.dims)]

    def __call__(self, X, which=None) -> np.ndarray:
        """
        Return the costs ``(s k,)`` of ``X`` ``(s k, d)``.

        Rows ``i k .. i k + k - 1`` by window ``which[i]`` (None: every window in turn).
        """
        X = np.asarray(X, float)
        which = np.arange(len(self.subs)) if which is None else np.asarray(which, int)
        S = len(which)
        if X.ndim != 2 or S == 0 or len(X) % S or X.shape[1] != self.dim:
            raise ValueError(f"X: shape {X.shape} is not ({S} k, {self.dim})")
        k = len(X) // S
        if not self.stacked:
            return np.concatenate([self.subs[s](X[i * k:(i + 1) * k, :self.dims[s]])
                                   for i, s in enumerate(which.tolist())])
        return self._stacked(X.reshape(S, k, self.dim), which)

    # ------------------------------------------------------------------ the stacked maps
    def _build_maps(self, costs) -> None:
        """
        Fold each window's linear maps and pinned points into ``F`` ``(S, R, d)`` and ``C``.

        Rows (padded to the stack's ``M`` samples and ``N`` middle points): for x then y, the
        ``M + N`` query points (samples, then middle points), the ``M + 1`` half chords, the
        ``N + 2`` scaled second derivatives at the knots; then the ``8 (N + 1)`` excursions
        of the control points out of the bounds. Padded rows are zero.
        """
        Ms = [c.num_interpolation_points for c in costs]
        Ns = [c.num_middle_points for c in costs]
        M, N = max(Ms), max(Ns)
        self.M, self.N = M, N
        comp_rows = 2 * M + 2 * N + 3
        R = 2 * comp_rows + 8 * (N + 1)
        S = len(costs)
        F = np.zeros((S, R, self.dim))
        C = np.zeros((S, R))
        valid = np.zeros((S, M + N), dtype=bool)  # the query points that are a window's
        sample_valid = np.zeros((S, M), dtype=bool)
        for s, (sub, cost) in enumerate(zip(self.subs, costs)):
            m, n = cost.num_interpolation_points, cost.num_middle_points
            lay = cost.layout
            full = np.zeros((lay.rows - lay.linear, 2 * n + 1))
            for rows, comp, Wc in cost._W_runs:
                full[rows, comp:2 * n:2] = Wc[:, :n]
                full[rows, 2 * n] = Wc[:, n]
            nq, B = m + n, lay.block
            src = []  # (rows of full, rows of the stack)
            for comp in (0, 1):
                base, out = comp * B, comp * comp_rows
                src += [(np.arange(base, base + m), out + np.arange(m)),
                        (np.arange(base + m, base + nq), out + M + np.arange(n)),
                        (np.arange(base + nq, base + nq + m + 1), out + M + N + np.arange(m + 1)),
                        (np.arange(base + nq + m + 1, base + B), out + 2 * M + N + 1
                         + np.arange(n + 2))]
            nbox = lay.rows - lay.linear - 2 * B
            src.append((np.arange(2 * B, 2 * B + nbox), 2 * comp_rows + np.arange(nbox)))
            frm = np.concatenate([a for a, _ in src])
            to = np.concatenate([b for _, b in src])
            free = sub._free
            pinned = np.setdiff1d(np.arange(2 * n), free)
            F[s, to, :len(free)] = full[frm][:, free]
            C[s, to] = full[frm][:, pinned] @ sub._x[pinned] + full[frm, 2 * n]
            valid[s, :m] = True
            valid[s, M:M + n] = True
            sample_valid[s, :m] = True
        self._F, self._C = F, C
        self._valid, self._sample_valid = valid, sample_valid
        cr = comp_rows  # the rows of each part, x then y (see above)
        self._at = _Rows(qx=slice(0, M + N), qy=slice(cr, cr + M + N),
                         hx=slice(M + N, 2 * M + N + 1), hy=slice(cr + M + N, cr + 2 * M + N + 1),
                         cx=slice(2 * M + N + 1, cr), cy=slice(cr + 2 * M + N + 1, 2 * cr),
                         box=slice(2 * cr, None))
        first = costs[0]
        self._penalty = np.array([c.penalty for c in costs])
        self._weight = np.array([c.cost_weight for c in costs])
        self._costs, self._centre = first.costs, first._centre

    def _stacked(self, X, which):
        """Return the costs ``(S k,)`` of ``X`` ``(S, k, d)`` of windows ``which`` at once."""
        S, k, _ = X.shape
        M, N, at = self.M, self.N, self._at
        F, C, idx, owner, sample = self._part(k, which)
        A = np.matmul(F, X.transpose(0, 2, 1))  # (S, R, k)
        A += C[:, :, None]
        qx, qy = A[:, at.qx], A[:, at.qy]
        hx, hy = A[:, at.hx], A[:, at.hy]
        cx, cy = A[:, at.cx], A[:, at.cy]
        e = hx * hx
        e += hy * hy  # (S, M + 1, k) squared half chords
        es = np.sqrt(e)
        length = 2.0 * es.sum(axis=1)  # (S, k)
        c2 = cx * cx
        c2 += cy * cy
        dev = np.sqrt(c2.max(axis=1))  # (S, k) the curve's deviation bound from its chords
        bounds_v = np.maximum(A[:, at.box], 0.0).sum(axis=1)
        mm = self._squares.margin
        need = np.full((S, M + N, k), mm)
        t = need[:, :M]
        np.maximum(e[:, :-1], e[:, 1:], out=t)  # the longer half chord at each sample
        t += np.square(mm + dev)[:, None, :]
        np.sqrt(t, out=t)
        z = np.empty(qx.shape, dtype=complex)
        z.real, z.imag = qx, qy
        v, inside = self._squares.stacked_terms(z.reshape(-1).take(idx),
                                                need.reshape(-1).take(idx), owner, sample, S * k)
        v = v.reshape(S, k) + bounds_v
        cost = v * self._penalty[which][:, None]
        cost += 1.0
        cost *= length
        if self._costs is not None:
            f = self._costs.at(qx[:, :M] + self._centre[0], qy[:, :M] + self._centre[1])
            wgt = np.where(self._sample_valid[which][:, :, None], es[:, :-1] + es[:, 1:], 0.0)
            cost += self._weight[which][:, None] * np.einsum("smk,smk->sk", f, wgt)
        cost[inside.reshape(S, k)] = np.inf
        self._offer(X, which, v, cost, length)
        return cost.reshape(-1)

    def gradient(self, X, which) -> np.ndarray:
        """
        Return the gradient ``(S, d)`` of each window's cost at its point ``X`` ``(S, d)``.

        Row ``i`` by window ``which[i]``, a descent direction for the refinement: the exact
        gradient of the length, of the bounds' excursions, and of the squares' terms of the
        samples that violate their need ``T``: ``T^2`` through its longer half chord and the
        deviation bound's largest knot curvature, the distance through the offset from the
        nearest point of the occupied cells within CELL_SEARCH_MAX cells (exact where the cost
        computed the distance exactly; where it took the lattice's upper bound, the exact
        distance's gradient stands for it). The traversal cost's is left out: None is returned
        when the windows have one, or are not :attr:`stacked`.
        """
        if not self.stacked or self._costs is not None:
            return None
        X = np.asarray(X, float)
        which = np.asarray(which, int)
        M, at = self.M, self._at
        F, C = self._F[which], self._C[which]
        A = np.einsum("srd,sd->sr", F, X) + C  # (S, R)
        hx, hy = A[:, at.hx], A[:, at.hy]
        e = hx * hx + hy * hy
        es = np.sqrt(e)
        length = 2.0 * es.sum(axis=1)
        cx, cy = A[:, at.cx], A[:, at.cy]
        dev = np.sqrt((cx * cx + cy * cy).max(axis=1))
        box = A[:, at.box]
        mm = self._squares.margin
        need = np.sqrt(np.maximum(e[:, :-1], e[:, 1:]) + np.square(mm + dev)[:, None])  # (S, M)
        z = A[:, at.qx][:, :M] + 1j * A[:, at.qy][:, :M]
        valid = self._sample_valid[which]
        idx = np.flatnonzero(valid)
        d = self._squares.distances(z.reshape(-1).take(idx), need.reshape(-1).take(idx))
        nd = need.reshape(-1).take(idx)
        bad = d < nd
        penalty = self._penalty[which]
        rows = idx[bad]  # the violating samples' flat (window, sample)
        v = np.maximum(box, 0.0).sum(axis=1)
        v += np.bincount(rows // M, weights=self._squares._excess(d, nd, np.flatnonzero(bad)),
                         minlength=len(which))
        G = np.zeros(A.shape)
        grow = (1.0 + penalty * v)[:, None] * 2.0 / np.where(es > 0, es, np.inf)
        G[:, at.hx] = grow * hx  # the length's
        G[:, at.hy] = grow * hy
        G[:, at.box] = (penalty * length)[:, None] * (box > 0)
        if len(rows):  # their terms' (after the length's: the half chords' rows add up)
            reach = int(np.ceil(float(nd[bad].max()) / self._squares.res))
            off = self._squares.offsets(z.reshape(-1).take(rows), min(reach, CELL_SEARCH_MAX))
            s_of, m_of = np.divmod(rows, M)
            scale = 2.0 * self._squares.inv_s2 * (penalty * length)[s_of]  # d cost / d (T^2 - d^2)
            G[s_of, at.qx.start + m_of] = -scale * off.real
            G[s_of, at.qy.start + m_of] = -scale * off.imag
            # T^2: the longer of the two half chords at the sample, and (margin + dev)^2
            j = m_of + (e[s_of, m_of + 1] > e[s_of, m_of])
            np.add.at(G, (s_of, at.hx.start + j), scale * hx[s_of, j])
            np.add.at(G, (s_of, at.hy.start + j), scale * hy[s_of, j])
            top = np.argmax(cx * cx + cy * cy, axis=1)
            sw = np.bincount(s_of, weights=scale, minlength=len(which))
            sw *= 2.0 * (mm + dev) / np.where(dev > 0, dev, np.inf)
            ar = np.arange(len(which))
            G[ar, at.cx.start + top] += sw * cx[ar, top]
            G[ar, at.cy.start + top] += sw * cy[ar, top]
        return np.einsum("srd,sr->sd", F, G)

    def _offer(self, X, which, v, cost, length) -> None:
        """Count the evaluations and offer each window's cheapest certified candidate."""
        ok = (v == 0.0) & np.isfinite(cost)
        best = np.where(ok, cost, np.inf).argmin(axis=1)
        for i, s in enumerate(which.tolist()):
            c = self.subs[s].cost
            c.evaluations += X.shape[1]
            j = int(best[i])
            if ok[i, j] and cost[i, j] < c.best.cost:
                c.best.cost = float(cost[i, j])
                c.best.x = self.subs[s].full(X[i, j, :self.dims[s]])

    def _part(self, k, which):
        """
        Return the maps of windows ``which`` and their points with ``k`` rows a window (kept).

        ``(F, C, index, owner, sample)``: the windows' maps, and of the gathered points (their
        windows' query points, padding left out) the flat index into ``(S, M + N, k)``, the row
        of ``X`` each belongs to and whether it is a sample.
        """
        key = (k, tuple(which.tolist()))
        got = self._points.get(key)
        if got is None:
            S, Q = len(which), self.M + self.N
            whole = S == len(self.subs) and bool(np.all(which == np.arange(S)))
            F, C = (self._F, self._C) if whole else (self._F[which], self._C[which])
            keep = np.broadcast_to(self._valid[which][:, :, None], (S, Q, k))
            idx = np.flatnonzero(keep)
            s_of, rest = np.divmod(idx, Q * k)
            q_of, j_of = np.divmod(rest, k)
            got = (F, C, idx, s_of * k + j_of, q_of < self.M)
            if len(self._points) >= 8:
                self._points.clear()
            self._points[key] = got
        return got
