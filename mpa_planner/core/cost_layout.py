"""
The buffer a :class:`~mpa_planner.core.objective.PathCost` evaluates a population in.

:func:`linear_maps` lays out the rows of the buffer ``A`` ``(rows, n)`` (rows: quantities,
columns: agents) and builds the matrices that fill them from the middle points in one product
each (:class:`BufferLayout`); :class:`Workspace` holds one thread's buffer for ``n`` agents with
its fixed views.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BufferLayout", "linear_maps", "Workspace"]


@dataclass(frozen=True)
class BufferLayout:
    """
    Where each quantity lives in the buffer ``A`` ``(rows, n)`` of :meth:`PathCost.terms`.

    Slices of rows (see :func:`linear_maps`): ``qq`` the squared norms of the
    ``num_queries`` query points (samples, then middle points), ``e`` the squared half
    chords, ``one`` ones, ``qx`` / ``qy`` the centred coordinates of the queries; certified
    only (else None): ``c2`` the scaled second derivatives at the knots, ``dev`` the
    curve-to-chord deviations, ``box`` the control points' excursions out of the bounds.
    ``block``: rows of a block, ``num_blocks`` of them; ``linear``: first row that
    ``W @ [X.T; 1]`` fills; ``rows``: rows of ``A``; ``summed``: first row the final product sums.
    """

    qq: slice
    e: slice
    one: slice
    qx: slice
    qy: slice
    block: int
    num_queries: int
    num_blocks: int
    linear: int
    rows: int
    summed: int
    c2: slice | None = None
    dev: slice | None = None
    box: slice | None = None


def linear_maps(scene, b, centre, tangents, certified: bool):
    """
    Return ``(layout, runs)``: the rows of ``A`` and the products that fill them.

    ``b``: the :class:`~mpa_planner.core.spline.SplineBasis`; ``centre`` ``(2,)`` the origin of
    the centred coordinates; ``tangents`` ``(T, 2)`` the clamped ends' dc/dt (a window's).
    Five blocks of ``B = Q + (M + 1) [+ (N + 2)]`` rows each: ``QQ`` (filled:
    ``|q|^2`` of the ``Q = M + N`` query points — samples, then middle points —,
    certified minus ``l^2``; then the squared half chords; then (certified)
    ``|c''|^2 (h^2/8)^2`` at the knots), ``ONE`` (1 for the queries), (certified)
    ``DEV`` (``e'`` for the samples, 0 for the middle points), ``X`` and ``Y``
    (centred x and y of the queries, the half chords with a zero row at both
    ends, c'' times ``h^2/8``). The first ``Q`` rows of the blocks, one block
    apart, are the second product's inputs; squaring ``X`` and ``Y`` and adding
    them fills ``QQ`` in one operation. Then (certified) the scaled excursions
    of the pieces' inner Bezier control points out of the four box edges
    ``(4 * 2 (N + 1))``. ``X``, ``Y`` and the box rows are ``W @ [X.T; 1]``; the
    last column of ``W`` holds the start, goal and constant terms. ``runs``: ``(rows of A from
    layout.linear, coordinate 0 / 1, matrix)``; a row of ``W`` sees only the x (or only the y)
    coordinates and the constant, so four products of half the width fill them.
    """
    n, m = b.num_middle_points, b.num_interpolation_points
    vals = b.values  # (M, N+2)
    half = np.zeros((m + 1, vals.shape[1]))
    half[1:-1] = 0.5 * np.diff(vals, axis=0)
    qmap = np.vstack([vals, np.eye(n + 2, vals.shape[1])[1:-1]])  # (Q, C)
    nq = qmap.shape[0]
    hh = (1.0 / (m - 1)) ** 2 / 8.0 * (1.0 + 1e-9)
    parts = [(qmap, 1.0, True), (half, 1.0, False)]  # (map, scale, a point map)
    if certified:
        parts.append((b.second_at_knots, hh, False))
    B = sum(p[0].shape[0] for p in parts)  # rows of a block
    nb = 5 if certified else 4
    x_block = (nb - 2) * B
    r = {"qq": slice(0, nq), "e": slice(nq, nq + m + 1), "one": slice(B, B + nq)}
    if certified:
        r["c2"] = slice(nq + m + 1, B)
        r["dev"] = slice(2 * B, 2 * B + nq)
    rows_of = _row_maker(scene, n, centre, tangents)
    W = [rows_of(blk, comp, scale, point) for comp in (0, 1) for blk, scale, point in parts]
    for comp, name in ((0, "x"), (1, "y")):
        base = x_block + comp * B
        r["q" + name] = slice(base, base + nq)
    pos = x_block + 2 * B
    ctrl = _inner_control_points(b)  # (2 (N+1), N+2)
    if certified:
        W += _box_rows(scene, centre, ctrl, rows_of)
        pos += 4 * len(ctrl)
    boxes = slice(x_block + 2 * B, pos) if certified else None
    layout = BufferLayout(block=B, num_queries=nq, num_blocks=nb, linear=x_block, rows=pos,
                          summed=boxes.start if certified else pos, box=boxes, **r)
    W = np.vstack(W)  # (rows - linear, 2N+1)
    cols = [np.r_[np.arange(comp, 2 * n, 2), 2 * n] for comp in (0, 1)]
    runs = [(slice(0, B), 0), (slice(B, 2 * B), 1)]
    if certified:
        c = len(ctrl)
        runs += [(slice(2 * B, 2 * B + 2 * c), 0), (slice(2 * B + 2 * c, 2 * B + 4 * c), 1)]
    return layout, [(sl, comp, np.ascontiguousarray(W[sl][:, cols[comp]])) for sl, comp in runs]


def _row_maker(scene, n, centre, tangents):
    """Return ``rows_of(map, coordinate, scale, point)``: rows of ``W`` from a basis map."""
    s, g = np.array(scene.start), np.array(scene.goal)

    def rows_of(blk, comp, scale, point):
        w = np.zeros((blk.shape[0], 2 * n + 1))
        w[:, comp:2 * n:2] = blk[:, 1:n + 1]
        w[:, -1] = blk[:, 0] * s[comp] + blk[:, n + 1] * g[comp]
        w[:, -1] += blk[:, n + 2:] @ tangents[:, comp]  # clamped ends: constants
        if point:  # rows sum to 1: centre them
            w[:, -1] -= centre[comp]
        return w * scale
    return rows_of


def _box_rows(scene, centre, ctrl, rows_of) -> list:
    """Rows of the control points' excursions out of each bounds edge, per 1 % of the diagonal."""
    x0, x1, y0, y1 = (v - centre[i // 2] for i, v in enumerate(np.ravel(scene.bounds)))
    sc = 1.0 / (0.01 * float(np.hypot(x1 - x0, y1 - y0)))  # excursions per 1 % of the diagonal
    out = []
    for comp, sign, edge in ((0, -1, x0), (0, 1, x1), (1, -1, y0), (1, 1, y1)):
        w = rows_of(ctrl, comp, sign * sc, True)
        w[:, -1] -= sign * sc * edge  # sc * (edge - c) or sc * (c - edge)
        out.append(w)
    return out


def _inner_control_points(b) -> np.ndarray:
    """
    Map ``(2 P, N+2)`` from the knots to the inner Bezier control points of the ``P`` pieces.

    A piece ``a0 + a1 s + a2 s^2 + a3 s^3`` (``s`` in [0, 1]) has control points
    ``a0``, ``a0 + a1/3``, ``a0 + 2 a1/3 + a2/3``, ``a0 + a1 + a2 + a3`` and lies in
    their convex hull; the outer two are knots, inside the bounds already.
    """
    c = b.coefficients  # (4, P, K), highest power first
    w = np.diff(b.knots_t)[:, None]
    a2, a1, a0 = c[1] * w**2, c[2] * w, c[3]  # (a3 is not needed)
    return np.vstack([a0 + a1 / 3.0, a0 + 2.0 * a1 / 3.0 + a2 / 3.0])


class Workspace:
    """
    Buffers of :meth:`PathCost.terms` for ``n`` agents, with their fixed views.

    One buffer holds ``A`` ``(rows, n)`` (layout: :class:`BufferLayout`)
    followed by the dense terms ``(K Q, n)`` of ``dense`` circles and a row of ones; its
    tail from the box rows on, ``Z``, is summed by one product at the end. The
    constant rows (the ones, and ``e`` = 0 at the middle points) persist between
    calls; the rest is overwritten by each call.
    """

    def __init__(self, lay: BufferLayout, m: int, n_mid: int, certified: bool, dense: int,
                 n: int):
        nq, B, R = lay.num_queries, lay.block, lay.rows
        k = dense
        self.xa = np.empty((2, n_mid + 1, n))  # x and y of the middle points, 1
        self.xa[:, -1] = 1.0
        self.buf = np.zeros((R + k * nq + 1, n))
        self.A = A = self.buf[:R]
        A[lay.one] = 1.0
        self.buf[-1] = 1.0
        x0 = lay.linear
        self.lin = A[x0:]
        self.xy = A[x0:x0 + 2 * B]  # the X and Y blocks
        self.sq = np.empty(self.xy.shape)
        self.sq_x, self.sq_y = self.sq[:B], self.sq[B:]
        self.QQ = A[:B]
        self.e = A[lay.e]
        self.es = np.empty(self.e.shape)
        self.e_lo, self.e_hi = self.e[:-1], self.e[1:]
        self.qq_m = A[:m]
        if certified:
            self.c2 = A[lay.c2]
            self.ll = np.empty((m, n))
            self.dev_m = A[lay.dev.start:lay.dev.start + m]
            self.box = A[lay.box]
        # the second product's inputs: the first Q rows of the first n_in blocks, B rows apart
        nb = lay.num_blocks
        self.aq = A[:nb * B].reshape(nb, B, n)[:, :nq].reshape(nb, nq * n)
        assert np.shares_memory(self.aq, A)
        self.P = self.buf[R:R + k * nq].reshape(k, nq * n)
        self.Z = self.buf[lay.summed:]
