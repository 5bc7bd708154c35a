"""
Several windows' sub-problems evaluated as one: a stack of independent costs.

The windows of one colour (every other window of a sweep, :mod:`~mpa_planner.core.windows`)
move disjoint middle points and none of them is another's context, so they can be optimised
side by side. One evaluation of a window's few candidates costs mostly its fixed overhead
(~0.15 ms against ~10 us a candidate, measured on a 24-variable window of a 512 x 512 maze), and
the map's squares' terms dominate it; :class:`WindowStack` maps every window's candidates through
its own spline and evaluates all their points against the map in one call
(:meth:`~mpa_planner.core.square_terms.SquareTerms.stacked_terms`). The values are those each
window's cost gives alone.

The optimisers see one problem of ``S`` populations (MPA's ``num_populations`` with
``independent=True``, the refinement's starts): rows ``s k .. (s + 1) k - 1`` of a call belong to
window ``s``. Windows have 2-24 free variables; the stack pads them to the largest, and the
padding is ignored.
"""

from __future__ import annotations

import numpy as np

__all__ = ["WindowStack"]


class WindowStack:
    """
    ``fun(X (S k, d)) -> (S k,)``: rows ``s k .. s k + k - 1`` evaluated by ``subs[s]``.

    ``subs``: :class:`~mpa_planner.core.windows.Pinned` costs of one map, their free entries
    ``d_s <= d``; ``lower``, ``upper`` ``(d,)`` (the workspace box, x and y alternating).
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
        self._squares = costs[0]._squares
        self.stacked = all(c.stackable for c in costs) and all(
            c._squares is not None and c._squares.margin == self._squares.margin
            and c.scene.grid is costs[0].scene.grid for c in costs)
        self._owners = {}  # rows per window -> (owner, sample) of the gathered points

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
        return self._stacked(X, k, which.tolist())

    def _stacked(self, X, k, which):
        """Return the costs of ``X`` ``(S k, d)`` (``S = len(which)``), the squares at once."""
        parts, wholes = [], []
        for i, s in enumerate(which):
            sub = self.subs[s]
            whole = sub._whole(X[i * k:(i + 1) * k, :self.dims[s]])
            wholes.append(whole)
            parts.append(sub.cost.square_inputs(whole))
        mm = self._squares.margin
        zs, needs = [], []
        for z, ll, e, _, _ in parts:
            t = np.sqrt(ll + ((mm + e) ** 2)[None, :]).ravel()
            need = np.full(len(z), mm)
            need[:len(t)] = t
            zs.append(z)
            needs.append(need)
        owner, sample = self._owners_of(k, which, [len(z) for z in zs],
                                        [p[1].size for p in parts])
        n = len(which) * k
        v, inside = self._squares.stacked_terms(np.concatenate(zs), np.concatenate(needs),
                                                owner, sample, n)
        out = np.empty(n)
        for i, (s, whole, (_, _, _, length, bounds_v)) in enumerate(zip(which, wholes, parts)):
            rows = slice(i * k, (i + 1) * k)
            out[rows] = self.subs[s].cost.finish(whole, length, bounds_v + v[rows],
                                                 inside[rows]).cost
        return out

    def _owners_of(self, k, which, points, samples):
        """Return ``(owner, sample)`` of the gathered points, ``k`` rows a window (cached)."""
        key = (k, tuple(which))
        got = self._owners.get(key)
        if got is None:
            owner, sample = [], []
            for i, (p, ms) in enumerate(zip(points, samples)):
                owner.append(i * k + np.arange(p) % k)
                mask = np.zeros(p, dtype=bool)
                mask[:ms] = True
                sample.append(mask)
            if len(self._owners) >= 8:
                self._owners.clear()
            got = self._owners[key] = (np.concatenate(owner), np.concatenate(sample))
        return got
