"""Exact clearances of polylines and cubic spline paths to circles.

Clearance is the signed distance to the nearest obstacle edge:
``min_j (dist(curve, centre_j) - r_j)``; negative means the curve enters an
obstacle. Points are complex numbers ``x + 1j*y``.

The spline clearance is certified: on a parameter interval ``[a, b]`` of one
cubic piece the curve stays within ``(b - a)^2 / 8 * max|c''|`` of its chord
(linear-interpolation error bound; ``c''`` is linear on a piece, so its norm
peaks at an end). Distance to the chord minus that bound is a lower bound,
the curve at the chord's closest point an upper bound; intervals that cannot
hold the minimum are pruned and the rest halved until the two bounds meet
within ``tol``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "spline_extent",
    "segment_distances",
    "polyline_clearance",
    "Clearance",
    "spline_clearance",
    "piece_coefficients",
]


def segment_distances(a: np.ndarray, b: np.ndarray, o: np.ndarray):
    """Distance from points ``o`` to segments ``[a, b]`` (broadcast complex arrays).

    Returns ``(distance, tau)``: ``tau`` in [0, 1] locates the closest point ``a + tau (b - a)``.
    """
    e = b - a
    w = o - a
    ee = (e.real * e.real + e.imag * e.imag)
    dot = w.real * e.real + w.imag * e.imag
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(ee > 0, dot / np.where(ee > 0, ee, 1.0), 0.0)
    tau = np.clip(tau, 0.0, 1.0)
    return np.abs(w - tau * e), tau


def candidate_obstacles(points: np.ndarray, reach: float, obstacles: np.ndarray, dense_below: int = 64):
    """Indices of the circles ``(K, 3)`` that can come within ``max(U, 0)`` of a curve lying within
    ``reach`` of the points ``(S,)`` complex (each on the curve), or None for all of them.

    ``U`` is an upper bound of the curve's clearance from the points (nearest centre
    by a k-d tree, minus its radius), so the kept circles hold the minimum and
    every circle the curve enters. A circle can come within ``c`` of the curve only
    with its centre within ``c + r_max + reach`` of a point. Below ``dense_below``
    circles all are kept.
    """
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    pts = np.asarray(points).ravel()
    if len(obs) <= dense_below or not len(pts):
        return None
    xy = np.column_stack([pts.real, pts.imag])
    tree = cKDTree(obs[:, :2])
    d, i = tree.query(xy)
    upper = float(np.min(d - obs[i, 2]))
    lists = tree.query_ball_point(xy, max(upper, 0.0) + float(obs[:, 2].max()) + float(reach))
    return np.unique(np.fromiter((j for lst in lists for j in lst), dtype=np.intp))


def polyline_clearance(points: np.ndarray, obstacles: np.ndarray, chunk: int = 1 << 20):
    """Exact clearance of the polyline through ``points`` ``(S,)`` complex to circles ``(K, 3)``.

    Returns ``(clearance, per_segment)``: the minimum over segments and
    obstacles of ``dist - r`` (``inf`` without obstacles) and the per-segment
    clearances ``(S - 1,)``, exact where negative or the minimum (above about
    64 circles only the circles that can matter are checked, see
    :func:`candidate_obstacles`; elsewhere a segment's value may be larger).
    """
    pts = np.asarray(points)
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    nseg = max(len(pts) - 1, 1)
    a = pts[:-1] if len(pts) > 1 else pts
    b = pts[1:] if len(pts) > 1 else pts
    per_seg = np.full(nseg, np.inf)
    if not len(obs):
        return np.inf, per_seg
    if nseg > 1:
        seg = np.abs(b - a)
        near = candidate_obstacles(pts, 0.5 * float(seg.max()), obs)  # a segment is within half of it of an end
        if near is not None:
            obs = obs[near]
    centres = obs[:, 0] + 1j * obs[:, 1]
    step = max(1, chunk // max(nseg, 1))
    for k0 in range(0, len(obs), step):
        c = centres[k0:k0 + step]
        d, _ = segment_distances(a[:, None], b[:, None], c[None, :])
        per_seg = np.minimum(per_seg, np.min(d - obs[k0:k0 + step, 2][None, :], axis=1))
    return float(per_seg.min()), per_seg


def spline_extent(coef: np.ndarray, breaks: np.ndarray):
    """Exact bounding box ``((xmin, xmax), (ymin, ymax))`` of a piecewise-cubic path.

    Extremes of each cubic coordinate lie at a piece's ends or where its derivative
    ``3 c3 u^2 + 2 c2 u + c1`` vanishes inside the piece.
    """
    widths = np.diff(breaks)
    out = []
    for comp in (np.real, np.imag):
        c3, c2, c1, c0 = (comp(coef[k]) for k in range(4))
        cand = [np.zeros_like(widths), widths]
        a, b, c = 3 * c3, 2 * c2, c1
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            for r in ((-b + sq) / (2 * a), (-b - sq) / (2 * a), -c / np.where(b != 0, b, np.nan)):
                ok = np.isfinite(r) & (r > 0) & (r < widths)
                cand.append(np.where(ok, r, 0.0))
        u = np.stack(cand)                                  # (5, P)
        v = ((c3 * u + c2) * u + c1) * u + c0
        out.append((float(v.min()), float(v.max())))
    return tuple(out)


def piece_coefficients(basis, knots: np.ndarray) -> np.ndarray:
    """Complex power-basis coefficients ``(4, P)`` of the path through ``knots`` ``(K,)`` complex."""
    return np.tensordot(basis.coefficients, knots, axes=([2], [0]))


@dataclass(frozen=True)
class Clearance:
    """Certified clearance: ``lower <= true minimum <= upper``, ``upper - lower <= tol``.

    ``t`` is the path parameter (0..1) of the closest approach and ``obstacle``
    the index of the obstacle there (-1 without obstacles).
    """

    lower: float
    upper: float
    t: float
    obstacle: int


def _eval(coef, piece, u):
    c3, c2, c1, c0 = coef[0, piece], coef[1, piece], coef[2, piece], coef[3, piece]
    z = ((c3 * u + c2) * u + c1) * u + c0
    acc = np.abs(6.0 * c3 * u + 2.0 * c2)
    return z, acc


def spline_clearance(coef: np.ndarray, breaks: np.ndarray, obstacles: np.ndarray,
                     tol: float = 1e-9, initial: int = 32, max_iter: int = 80) -> Clearance:
    """Certified clearance of a piecewise-cubic path to circles.

    ``coef`` ``(4, P)`` complex power-basis coefficients per piece in the local
    variable ``u = t - breaks[p]``; ``breaks`` ``(P + 1,)``; ``obstacles`` ``(K, 3)``.
    """
    obs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if not len(obs):
        return Clearance(np.inf, np.inf, 0.0, -1)
    npieces = coef.shape[1]
    widths = np.diff(breaks)
    frac = np.linspace(0.0, 1.0, initial + 1)
    piece = np.repeat(np.arange(npieces), initial)
    a = (frac[:-1][None, :] * widths[:, None]).ravel()
    b = (frac[1:][None, :] * widths[:, None]).ravel()
    za, aa = _eval(coef, piece, a)
    zb, ab = _eval(coef, piece, b)
    dev = (b - a) ** 2 / 8.0 * np.maximum(aa, ab)
    mid = 0.5 * (za + zb)
    reach = 0.5 * np.abs(zb - za) + dev                      # curve within this of mid
    # Many circles: only those that can hold the minimum (the ends lie on the curve,
    # every curve point within reach of an end + half its chord).
    near = candidate_obstacles(np.concatenate([za, zb]), float(np.max(reach + 0.5 * np.abs(zb - za))), obs)
    index = np.arange(len(obs)) if near is None else near
    obs = obs[index]
    centres = obs[:, 0] + 1j * obs[:, 1]
    radii = obs[:, 2]
    # First pass: every interval against every (remaining) obstacle, pruned by a cheap disc test.
    dmid = np.abs(mid[:, None] - centres[None, :]) - radii[None, :]
    upper0 = float(np.min(np.minimum(np.abs(za[:, None] - centres[None, :]),
                                     np.abs(zb[:, None] - centres[None, :])) - radii[None, :]))
    ii, kk = np.nonzero(dmid - reach[:, None] <= upper0)
    piece, a, b, k = piece[ii], a[ii], b[ii], kk
    best_upper, best_t, best_k = np.inf, 0.0, -1
    lower = -np.inf
    for _ in range(max_iter):
        za, aa = _eval(coef, piece, a)
        zb, ab = _eval(coef, piece, b)
        dev = (b - a) ** 2 / 8.0 * np.maximum(aa, ab)
        d, tau = segment_distances(za, zb, centres[k])
        lb = d - dev - radii[k]
        u = a + tau * (b - a)
        zu, _ = _eval(coef, piece, u)
        ub = np.abs(zu - centres[k]) - radii[k]
        j = int(np.argmin(ub))
        if ub[j] < best_upper:
            best_upper = float(ub[j])
            best_t = float(breaks[piece[j]] + u[j])
            best_k = int(index[k[j]])
        lower = float(lb.min())
        if best_upper - lower <= tol:
            break
        keep = lb <= best_upper
        piece, a, b, k = piece[keep], a[keep], b[keep], k[keep]
        m = 0.5 * (a + b)
        piece = np.concatenate([piece, piece])
        k = np.concatenate([k, k])
        a, b = np.concatenate([a, m]), np.concatenate([m, b])
    return Clearance(min(lower, best_upper), best_upper, best_t, best_k)
