"""The path cost of the paper (Eqs 7-13) and its certified variant, vectorised.

A population ``X`` has shape ``(n, 2N)``: row ``i`` holds the middle points
of agent ``i`` as ``[x1, y1, ..., xN, yN]``. Both objectives share the
paper's form ``cost = L (1 + rho V)``, ``L`` the length of the ``M``-point
polyline and ``cost = inf`` when a middle point lies inside an (inflated)
obstacle; they differ in the violation ``V = sum_ij max(1 - d_ij / r_j, 0)``:

- ``"paper"``: ``d_ij`` is the distance from interpolation point ``i`` to
  centre ``j`` (Eqs 9-11). Only the samples are checked.
- ``"certified"``: ``d_ij`` is a lower bound of the distance from the
  *continuous* spline piece between samples ``i`` and ``i + 1`` to centre ``j``:
  the exact distance to the chord minus the chord's proven deviation bound
  ``h^2 / 8 * max|c''|``. So ``V == 0`` proves that the whole curve, and the
  ``M``-point polyline as well, keeps the margin from every obstacle.

  The certified objective also keeps the whole curve inside the workspace
  bounds (the paper bounds only the middle points): a chord whose reach disc
  leaves the box adds ``excursion / (0.01 * diagonal)`` to ``V``.

Radii are inflated by ``margin`` in both. Cost is evaluated for the whole
population with a few array operations: obstacles near each sample are
found with a dense filter (a matrix product) or, above ``grid_threshold``
obstacles, with an :class:`~mpa_planner.core.spatial.ObstacleGrid`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import InvalidValueError, Scene
from .spatial import ObstacleGrid
from .spline import spline_basis

__all__ = ["PathCost", "CostTerms", "OBJECTIVES"]

OBJECTIVES = ("certified", "paper")
PAD_FACTOR = 1.0   # grid cell = PAD_FACTOR x the straight chord length (span / (M - 1)), measured best
_SLACK = 1e-6   # m; the distance filters keep this much extra, so rounding never drops a pair


@dataclass
class CostTerms:
    """Per-agent terms, each ``(n,)``: length L, violation V, middle point inside, cost."""

    length: np.ndarray
    violation: np.ndarray
    inside: np.ndarray
    cost: np.ndarray


class PathCost:
    """Callable cost ``X (n, 2N) -> (n,)`` of a scene; see the module docstring.

    Attributes: ``lower``, ``upper`` ``(2N,)`` bounds of the decision vector,
    ``basis`` (:class:`~mpa_planner.core.spline.SplineBasis`), ``evaluations``
    (agents evaluated so far).
    """

    def __init__(self, scene: Scene, num_middle_points: int = 4, num_interpolation_points: int = 100,
                 penalty: float = 100.0, margin: float = 0.0, objective: str = "certified",
                 grid_threshold: int = 64):
        if objective not in OBJECTIVES:
            raise InvalidValueError("objective", objective, f"must be one of {OBJECTIVES}")
        penalty = float(penalty)
        if not np.isfinite(penalty) or penalty < 0:
            raise InvalidValueError("penalty", penalty, "must be finite and >= 0")
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0:
            raise InvalidValueError("margin", margin, "must be finite and >= 0")
        self.scene = scene
        self.objective = objective
        self.penalty = penalty
        self.margin = margin
        try:
            b = spline_basis(int(num_middle_points), int(num_interpolation_points))
        except ValueError as e:
            field = "num_middle_points" if "middle" in str(e) else "num_interpolation_points"
            value = num_middle_points if field == "num_middle_points" else num_interpolation_points
            raise InvalidValueError(field, value, str(e).split(": ", 1)[-1]) from None
        self.basis = b
        n, m = b.num_middle_points, b.num_samples
        self.num_middle_points, self.num_samples = n, m
        self.dim = 2 * n
        self.lower = np.tile(scene.lower, n)
        self.upper = np.tile(scene.upper, n)
        self._build_maps(scene, b)
        obs = scene.obstacle_array
        self.num_obstacles = len(obs)
        self._ox, self._oy = obs[:, 0].copy(), obs[:, 1].copy()
        self._rm = obs[:, 2] + margin
        self._inv_rm = 1.0 / self._rm if len(obs) else np.zeros(0)
        # [-2ox, -2oy, |o|^2 - r^2, 1, -2r] @ [qx; qy; 1; |q|^2 - reach^2; reach]
        #   = |q - o|^2 - (r + reach)^2, negative where the pair may violate
        rs = self._rm + _SLACK
        self._rs2 = rs ** 2
        rows = [np.column_stack([-2.0 * obs[:, 0], -2.0 * obs[:, 1], obs[:, 0] ** 2 + obs[:, 1] ** 2 - rs ** 2,
                                 np.ones(len(obs)), -2.0 * rs])]
        if objective == "certified":
            # the bounds as four half-planes: value = distance of the reach disc inside the
            # box edge, negative (an excursion) where the curve may leave the box
            (x0, x1), (y0, y1) = scene.bounds
            rows.append(np.array([[1.0, 0.0, -x0, 0.0, -1.0], [-1.0, 0.0, x1, 0.0, -1.0],
                                  [0.0, 1.0, -y0, 0.0, -1.0], [0.0, -1.0, y1, 0.0, -1.0]]))
        self._O_aug = np.vstack(rows)
        self._n_rows = len(self._O_aug)
        self.grid: ObstacleGrid | None = None
        if len(obs) > grid_threshold:
            span = abs(complex(*scene.goal) - complex(*scene.start))
            diag = float(np.hypot(*(scene.upper - scene.lower)))
            pad = max(PAD_FACTOR * span / (m - 1), 0.005 * diag, 1e-6)
            self.grid = ObstacleGrid(obs[:, 0] + 1j * obs[:, 1], self._rm, pad=pad)
        self.evaluations = 0

    def _build_maps(self, scene: Scene, b) -> None:
        """Column blocks of the linear map ``A = [X, 1] @ W`` (rows: agents, columns: quantities).

        Blocks: chords dx, dy ``(M-1)`` each; (certified) c'' at the knots
        ``(N+2)`` each; then the query block of ``Q = q + N`` columns each: x, y,
        1, ``|.|^2 - reach^2`` and ``reach`` of the query points (chord midpoints,
        or samples for the paper objective) followed by the N middle points
        (reach 0). The last two are filled after the product. The last row of
        ``W`` holds the start and goal terms.
        """
        n, m = b.num_middle_points, b.num_samples
        s, g = np.array(scene.start), np.array(scene.goal)
        vals = b.values                                                   # (M, N+2)
        chords = np.diff(vals, axis=0)                                    # (M-1, N+2)
        query = 0.5 * (vals[:-1] + vals[1:]) if self.objective == "certified" else vals
        qmap = np.vstack([query, np.eye(n + 2)[1:-1]])                    # (Q, N+2)
        nq = qmap.shape[0]
        blocks = [("dx", chords, 0), ("dy", chords, 1)]
        if self.objective == "certified":
            blocks += [("c2x", b.second_at_knots, 0), ("c2y", b.second_at_knots, 1)]
        blocks += [("qx", qmap, 0), ("qy", qmap, 1)]
        cols, self._cols, pos = [], {}, 0
        for name, blk, comp in blocks:
            w = np.zeros((2 * n + 1, blk.shape[0]))
            w[comp:2 * n:2, :] = blk[:, 1:-1].T
            w[-1, :] = blk[:, 0] * s[comp] + blk[:, -1] * g[comp]
            cols.append(w)
            self._cols[name] = pos
            pos += blk.shape[0]
        for name, value in (("ones", 1.0), ("qq", 0.0), ("reach", 0.0)):
            w = np.zeros((2 * n + 1, nq))
            w[-1, :] = value
            cols.append(w)
            self._cols[name] = pos
            pos += nq
        self._W = np.ascontiguousarray(np.hstack(cols))                   # (2N+1, R)
        self._width = pos
        self._nq_points = query.shape[0]
        self._nq = nq
        c = self._cols
        self._gather_cols = np.array([c["qx"], c["qy"], c["dx"], c["dy"]], dtype=np.intp)
        self._hh = (1.0 / (m - 1)) ** 2 / 8.0 * (1.0 + 1e-9)
        (self._bx0, self._bx1), (self._by0, self._by1) = scene.bounds
        self._inv_bscale = 1.0 / (0.01 * float(np.hypot(self._bx1 - self._bx0, self._by1 - self._by0)))

    # ------------------------------------------------------------------ public
    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.terms(X).cost

    def samples(self, X: np.ndarray) -> np.ndarray:
        """Interpolation points ``(n, M)`` complex of a population ``(n, 2N)``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        vals = self.basis.values
        s, g = complex(*self.scene.start), complex(*self.scene.goal)
        z = X[:, 0::2] + 1j * X[:, 1::2]
        return z @ vals[:, 1:-1].T + vals[:, 0] * s + vals[:, -1] * g

    def terms(self, X: np.ndarray) -> CostTerms:
        """Length, violation, middle-point-inside flag and cost of each agent of ``X`` ``(n, 2N)``."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        n = X.shape[0]
        self.evaluations += n
        c = self._cols
        m1 = self.num_samples - 1
        Xa = np.empty((n, self.dim + 1))
        Xa[:, :-1] = X
        Xa[:, -1] = 1.0
        A = Xa @ self._W                                                  # (n, R)
        dx, dy = A[:, c["dx"]:c["dx"] + m1], A[:, c["dy"]:c["dy"] + m1]  # (n, M-1)
        sq = dx * dx
        sq += dy * dy
        seglen = np.sqrt(sq)
        length = seglen.sum(axis=1)
        if self.num_obstacles == 0 and self.objective == "paper":
            zero = np.zeros(n)
            return CostTerms(length, zero, zero.astype(bool), length.copy())
        nq, q = self._nq, self._nq_points
        qx, qy = A[:, c["qx"]:c["qx"] + nq], A[:, c["qy"]:c["qy"] + nq]  # (n, Q)
        qq = A[:, c["qq"]:c["qq"] + nq]
        np.multiply(qx, qx, out=qq)
        qq += qy * qy
        if self.objective == "certified":
            # Proven chord deviation bound per agent: h^2/8 * max_t |c''(t)|; c'' is
            # piecewise linear in t, so its norm peaks at a knot.
            npk = self.num_middle_points + 2
            c2x, c2y = A[:, c["c2x"]:c["c2x"] + npk], A[:, c["c2y"]:c["c2y"] + npk]
            c2 = c2x * c2x
            c2 += c2y * c2y
            dev = np.sqrt(c2.max(axis=1))
            dev *= self._hh
            dev += 1e-12                                                  # (n,)
            reach = 0.5 * np.sqrt(sq.max(axis=1)) + dev                  # curve within reach of a midpoint
        else:
            dev = reach = None
        bounds_v = None
        if self.grid is not None:
            ii, ss, kk, inside = self._grid_candidates(A, qx, qy, seglen, dev)
        else:
            if reach is not None:
                # per chord: the curve between two samples lies within half the chord
                # plus the deviation bound of the chord's midpoint
                r_seg = A[:, c["reach"]:c["reach"] + q]
                np.multiply(seglen, 0.5, out=r_seg)
                r_seg += dev[:, None]
                qq[:, :q] -= r_seg * r_seg
            qaug = A[:, c["qx"]:c["reach"] + nq].reshape(n, 5, nq)
            prod = np.matmul(self._O_aug, qaug)                           # (n, K [+ 4], Q)
            flat = np.flatnonzero(prod[:, :, :q] < 0.0)
            ik, ss = np.divmod(flat, q)
            ii, kk = np.divmod(ik, self._n_rows)
            # a middle point inside an inflated obstacle (within the 1e-6 m slack)
            knots = prod[:, :self.num_obstacles, q:] < 0.0
            inside = knots.any(axis=(1, 2)) if knots.any() else np.zeros(n, dtype=bool)
            if dev is not None and len(kk) and kk.max() >= self.num_obstacles:
                out = kk >= self.num_obstacles                           # the bounds half-planes
                excursion = -prod.ravel().take(ik[out] * nq + ss[out])
                bounds_v = np.bincount(ii[out], weights=excursion, minlength=n) * self._inv_bscale
                keep = ~out
                ii, ss, kk, ik = ii[keep], ss[keep], kk[keep], ik[keep]
            if dev is None and len(ii):
                # paper objective: the product already holds d^2 - (r + slack)^2
                d = np.sqrt(np.maximum(prod.ravel().take(ik * nq + ss) + self._rs2[kk], 0.0))
                v = 1.0 - d * self._inv_rm[kk]
                np.maximum(v, 0.0, out=v)
                violation = np.bincount(ii, weights=v, minlength=n)
                cost = length * (1.0 + self.penalty * violation)
                if inside.any():
                    cost[inside] = np.inf
                return CostTerms(length, violation, inside, cost)
        if len(ii):
            g = A.ravel().take((ii * self._width + ss)[:, None] + self._gather_cols)
            wx = self._ox[kk] - g[:, 0]                                   # centre - query point
            wy = self._oy[kk] - g[:, 1]
            if dev is not None:
                # closest point of the chord  mid + u e,  |u| <= 1/2
                ex, ey = g[:, 2], g[:, 3]
                ee = ex * ex + ey * ey
                ee[ee == 0] = 1.0
                u = (wx * ex + wy * ey) / ee
                u = np.minimum(np.maximum(u, -0.5), 0.5)
                wx -= u * ex
                wy -= u * ey
                d = np.sqrt(wx * wx + wy * wy) - dev[ii]
            else:
                d = np.sqrt(wx * wx + wy * wy)
            v = 1.0 - d * self._inv_rm[kk]
            np.maximum(v, 0.0, out=v)
            violation = np.bincount(ii, weights=v, minlength=n)
        else:
            violation = np.zeros(n)
        if dev is not None:
            if self.grid is not None:
                violation = violation + self._bounds_violation(qx[:, :q], qy[:, :q], 0.5 * seglen + dev[:, None])
            elif bounds_v is not None:
                violation = violation + bounds_v
        cost = length * (1.0 + self.penalty * violation)
        if inside.any():
            cost[inside] = np.inf
        return CostTerms(length, violation, inside, cost)

    # ----------------------------------------------------------------- private
    def _bounds_violation(self, mx, my, r):
        """``(n,)`` excursion of the chords' reach discs (centres ``(n, q)``, radii ``r`` ``(n, q)``)
        outside the bounds, scaled (0 when inside)."""
        out = (np.maximum(self._bx0 - (mx - r), 0.0) + np.maximum((mx + r) - self._bx1, 0.0)
               + np.maximum(self._by0 - (my - r), 0.0) + np.maximum((my + r) - self._by1, 0.0))
        return out.sum(axis=1) * self._inv_bscale

    def _grid_candidates(self, A, qx, qy, seglen, dev):
        """Candidates from the grid index; ``qx``, ``qy`` ``(n, Q)`` (query points, then middle points).

        A chord longer than the grid's pad allows is split into sub-chords, each
        looked up by its own midpoint; pairs found twice are merged.
        """
        q = self._nq_points
        grid = self.grid
        px, py = qx[:, q:], qy[:, q:]                                    # middle points (n, N)
        inside = self._lookup(px, py, None)[3]
        qx, qy = qx[:, :q], qy[:, :q]
        n = qx.shape[0]
        if dev is None:                                                   # sample points
            ii, ss, kk, _ = self._lookup(qx, qy, None)
            return ii, ss, kk, inside
        c = self._cols
        m1 = q
        half = 0.5 * seglen                                              # (n, q)
        room = grid.pad - dev                                            # (n,)
        tight = room < 0.25 * grid.pad                                   # absurd curvature: check all
        room = np.maximum(room, 0.25 * grid.pad)
        pieces = np.maximum(np.ceil(half / room[:, None]), 1.0).astype(np.intp)
        pieces[tight] = 1
        parts = []
        if np.all(pieces == 1):
            i, s_, k, _ = self._lookup(qx, qy, half + dev[:, None])
            ok = ~tight[i]
            parts.append((i[ok], s_[ok], k[ok]))
        else:
            counts = pieces.ravel()
            seg = np.repeat(np.arange(n * m1), counts)
            local = np.arange(seg.size) - np.repeat(np.cumsum(counts) - counts, counts)
            jj = counts[seg]
            frac = (local + 0.5) / jj - 0.5                               # sub-chord centres along the chord
            si, ss_ = np.divmod(seg, m1)
            ex = A[si, c["dx"] + ss_]
            ey = A[si, c["dy"] + ss_]
            cx = qx[si, ss_] + frac * ex
            cy = qy[si, ss_] + frac * ey
            sub_reach = half[si, ss_] / jj + dev[si]
            sub, k = grid.pairs(cx, cy)
            ddx = cx[sub] - self._ox[k]
            ddy = cy[sub] - self._oy[k]
            lim = self._rm[k] + sub_reach[sub] + _SLACK
            hit = ddx * ddx + ddy * ddy < lim * lim
            key = seg[sub[hit]] * self.num_obstacles + k[hit]
            split = jj[sub[hit]] > 1                                     # only split chords repeat pairs
            if split.any():
                key = np.concatenate([key[~split], np.unique(key[split])])
            segk, k = np.divmod(key, self.num_obstacles)
            i, s_ = np.divmod(segk, m1)
            ok = ~tight[i]
            parts.append((i[ok], s_[ok], k[ok]))
        if tight.any():                                                  # dense, for those agents only
            rows = np.nonzero(tight)[0]
            dx_ = qx[rows][:, :, None] - self._ox
            dy_ = qy[rows][:, :, None] - self._oy
            lim = self._rm + (half[rows] + dev[rows, None] + _SLACK)[:, :, None]
            i, s_, k = np.nonzero(dx_ * dx_ + dy_ * dy_ < lim * lim)
            parts.append((rows[i], s_, k))
        if len(parts) == 1:
            ii, ss, kk = parts[0]
        else:
            ii, ss, kk = (np.concatenate(p) for p in zip(*parts))
        return ii, ss, kk, inside

    def _lookup(self, qx, qy, reach):
        """Grid candidates of points ``(n, q)`` within ``reach`` ``(n, q)`` (None: 0) of an inflated circle.

        Returns ``(agent, index, obstacle, inside)``; ``inside`` ``(n,)`` is True
        where a point lies strictly inside a circle (computed with ``reach=None``).
        """
        n, q = qx.shape
        fx, fy = qx.ravel(), qy.ravel()
        pid, k = self.grid.pairs(fx, fy)
        ddx = fx[pid] - self._ox[k]
        ddy = fy[pid] - self._oy[k]
        d2 = ddx * ddx + ddy * ddy
        r = self._rm[k]
        inside = None
        if reach is None:
            inside = np.zeros(n, dtype=bool)
            inside[pid[d2 < r * r] // q] = True
            lim = r + _SLACK
        else:
            lim = r + reach.ravel()[pid] + _SLACK
        hit = d2 < lim * lim
        ii, ss = np.divmod(pid[hit], q)
        return ii, ss, k[hit], inside
