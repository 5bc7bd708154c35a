"""
Exact shortest collision-free path of a point among circles (tangent visibility graph).

The shortest path among disjoint or overlapping discs consists of straight
tangent segments and arcs of the circles' boundaries. The graph holds start,
goal and every tangent point: tangents from start and goal to each circle,
the (up to four) bitangents of every pair of circles, and the boundary arcs
between consecutive tangent points of a circle. A segment or arc is kept
only if it enters no circle and stays inside the workspace bounds; Dijkstra
on that graph gives the exact optimum. Circles may be inflated by a margin.

Cost is O(K^3) in the number of circles K: meant as a baseline and for
seeding, for scenes of up to a few hundred circles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .geometry import segment_distances
from .scene import InvalidValueError, Scene

__all__ = ["ShortestPath", "shortest_path"]

_TAU = 2.0 * np.pi


@dataclass(frozen=True)
class ShortestPath:
    """
    A shortest path: ``length`` (inf when unreachable), ``path`` ``(K, 2)``, ``reachable``.

    The polyline samples the arcs.
    """

    length: float
    path: np.ndarray
    reachable: bool
    margin: float = 0.0


def _unit(a):
    return np.exp(1j * a)


def shortest_path(
    scene: Scene, margin: float = 0.0, max_obstacles: int = 400, arc_step: float = 0.02
) -> ShortestPath:
    """
    Return the shortest path from start to goal avoiding the circles grown by ``margin``.

    ``arc_step``: angular step (rad) used only to sample arcs into ``path``.
    Start or goal inside a (grown) circle, or enclosed, gives ``reachable=False``.
    """
    margin = float(margin)
    if not np.isfinite(margin) or margin < 0:
        raise InvalidValueError("margin", margin, "must be finite and >= 0")
    obs = scene.obstacle_array
    if len(obs) > max_obstacles:
        raise InvalidValueError("obstacles", len(obs), f"more than max_obstacles={max_obstacles}")
    c = obs[:, 0] + 1j * obs[:, 1]
    r = obs[:, 2] + margin
    s, g = complex(*scene.start), complex(*scene.goal)
    (x0, x1), (y0, y1) = scene.bounds
    scale = max(1.0, float(np.max(np.abs(np.r_[obs[:, :2].ravel(), x0, x1, y0, y1]))))
    tol = 1e-9 * scale
    unreachable = ShortestPath(np.inf, np.zeros((0, 2)), False, margin)
    if len(c) and (np.any(np.abs(s - c) < r - tol) or np.any(np.abs(g - c) < r - tol)):
        return unreachable
    pts, owner, seg_a, seg_b = _tangent_points(c, r, s, g, tol)
    node_ok = _usable(pts, c, r, scene.bounds, tol)
    edges = _Edges()
    _straight_edges(edges, pts, node_ok, seg_a, seg_b, c, r, tol)
    for k in range(len(c)):
        _arc_edges(edges, k, pts, owner, node_ok, c, r, scene.bounds, tol)
    dist, chain = edges.shortest(len(pts))
    if chain is None:
        return unreachable
    poly = _polyline(chain, pts, edges, c, r, arc_step)
    return ShortestPath(float(dist), np.column_stack([poly.real, poly.imag]), True, margin)


def _tangent_points(c, r, s, g, tol):
    """
    Return the graph's nodes and candidate straight edges.

    Nodes ``pts`` complex: start (0), goal (1), then the tangent points, each on circle
    ``owner`` (-1 for start and goal): tangents from start and goal to each circle, the (up to
    four) bitangents of every pair. ``seg_a``, ``seg_b``: the segments' end nodes.
    """
    pts = [s, g]
    owner = [-1, -1]
    seg_a, seg_b = [0], [1]  # candidate straight edges (node indices)

    def add_point(k, z):
        pts.append(z)
        owner.append(k)
        return len(pts) - 1

    K = len(c)
    for k in range(K):  # tangents from start and goal
        for end in (0, 1):
            p = pts[end]
            d = abs(p - c[k])
            if d <= r[k] + tol:  # on the circle: the point itself
                continue
            phi = np.angle(p - c[k])
            alpha = np.arccos(r[k] / d)
            for sign in (1.0, -1.0):
                seg_a.append(end)
                seg_b.append(add_point(k, c[k] + r[k] * _unit(phi + sign * alpha)))
    for i in range(K):  # bitangents
        for j in range(i + 1, K):
            v = c[j] - c[i]
            d = abs(v)
            th = np.angle(v)
            if d > abs(r[i] - r[j]) + tol:  # outer
                beta = np.arccos((r[i] - r[j]) / d)
                for sign in (1.0, -1.0):
                    n = _unit(th + sign * beta)
                    seg_a.append(add_point(i, c[i] + r[i] * n))
                    seg_b.append(add_point(j, c[j] + r[j] * n))
            if d > r[i] + r[j] + tol:  # inner
                beta = np.arccos((r[i] + r[j]) / d)
                for sign in (1.0, -1.0):
                    n = _unit(th + sign * beta)
                    seg_a.append(add_point(i, c[i] + r[i] * n))
                    seg_b.append(add_point(j, c[j] - r[j] * n))
    return np.array(pts), np.array(owner), np.array(seg_a), np.array(seg_b)


def _outside(z, bounds, tol):
    """Whether points ``z`` (complex) lie outside ``bounds`` by more than ``tol``."""
    (x0, x1), (y0, y1) = bounds
    return (z.real < x0 - tol) | (z.real > x1 + tol) | (z.imag < y0 - tol) | (z.imag > y1 + tol)


def _usable(pts, c, r, bounds, tol):
    """Return which nodes are usable: inside the bounds and in no circle."""
    (x0, x1), (y0, y1) = bounds
    inside_bounds = (
        (pts.real >= x0 - tol)
        & (pts.real <= x1 + tol)
        & (pts.imag >= y0 - tol)
        & (pts.imag <= y1 + tol)
    )
    if not len(c):
        return inside_bounds
    # a node inside another circle is unusable
    return inside_bounds & ~np.any(np.abs(pts[:, None] - c[None, :]) < r[None, :] - tol, axis=1)


class _Edges:
    """The graph's edges: ``(u, v) -> (weight, arc or None)``, keeping the shortest of each."""

    def __init__(self):
        self.edges = {}

    def add(self, u, v, w, arc=None):
        u, v = int(u), int(v)
        if (u, v) not in self.edges or w < self.edges[(u, v)][0]:
            self.edges[(u, v)] = (w, arc)

    def arc(self, u, v):
        """Return the arc ``(circle, start angle, sweep)`` of edge ``u -> v``, or None."""
        return self.edges[(u, v)][1]

    def shortest(self, npts: int):
        """Return ``(length, node chain from start to goal)``, or ``(inf, None)``."""
        keys = np.array(list(self.edges.keys()), dtype=int).reshape(-1, 2)
        wts = np.array([e[0] for e in self.edges.values()], dtype=float)
        # tiny positive weight for zero-length joins so the sparse graph keeps them
        graph = coo_matrix(
            (np.maximum(wts, 1e-15), (keys[:, 0], keys[:, 1])), shape=(npts, npts)
        ).tocsr()
        dist, pred = dijkstra(graph, directed=True, indices=0, return_predecessors=True)
        if not np.isfinite(dist[1]):
            return np.inf, None
        chain = [1]
        while chain[-1] != 0:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        return dist[1], chain


def _straight_edges(edges, pts, node_ok, seg_a, seg_b, c, r, tol) -> None:
    """Add the candidate segments between usable nodes that enter no circle, both ways."""
    ok = node_ok[seg_a] & node_ok[seg_b]
    seg_a, seg_b = seg_a[ok], seg_b[ok]
    if len(c) and len(seg_a):
        d, _ = segment_distances(pts[seg_a][:, None], pts[seg_b][:, None], c[None, :])
        free = np.all(d >= r[None, :] - tol, axis=1)
        seg_a, seg_b = seg_a[free], seg_b[free]
    for u, v, w in zip(seg_a, seg_b, np.abs(pts[seg_a] - pts[seg_b])):
        edges.add(u, v, w)
        edges.add(v, u, w)


def _arc_edges(edges, k, pts, owner, node_ok, c, r, bounds, tol) -> None:
    """Add the arcs of circle ``k`` between consecutive tangent points, where they are free."""
    nodes = np.nonzero((owner == k) & node_ok)[0]
    if len(nodes) < 2:
        return
    ang = np.mod(np.angle(pts[nodes] - c[k]), _TAU)
    order = np.argsort(ang)
    nodes, ang = nodes[order], ang[order]
    blocked = _blocked(k, c, r, tol)
    for a_i in range(len(nodes)):
        b_i = (a_i + 1) % len(nodes)
        u, v = nodes[a_i], nodes[b_i]
        sweep = np.mod(ang[b_i] - ang[a_i], _TAU)
        if sweep <= 1e-12:  # coincident tangent points: join them
            edges.add(u, v, 0.0)
            edges.add(v, u, 0.0)
            continue
        free = True
        for start, width in blocked:
            s0 = np.mod(start - ang[a_i], _TAU)
            if s0 < sweep - 1e-12 or s0 + width > _TAU + 1e-12:
                free = False
                break
        if free:  # stays inside the bounds?
            test = np.mod(np.array([0, 0.5, 1.0, 1.5]) * np.pi - ang[a_i], _TAU)
            zz = c[k] + r[k] * _unit(ang[a_i] + test[test < sweep])
            if np.any(_outside(zz, bounds, tol)):
                free = False
        if free:
            edges.add(u, v, r[k] * sweep, (k, ang[a_i], sweep))
            edges.add(v, u, r[k] * sweep, (k, ang[a_i] + sweep, -sweep))


def _blocked(k, c, r, tol) -> list:
    """Return the angular intervals ``(start, width)`` of circle ``k`` inside other circles."""
    blocked = []
    for j in range(len(c)):
        if j == k:
            continue
        d = abs(c[j] - c[k])
        if d >= r[k] + r[j] - tol or d + r[k] <= r[j] + tol or d + r[j] <= r[k] - tol:
            continue  # apart, k inside j (its nodes are dropped), j inside k
        gam = np.arccos(np.clip((r[k] ** 2 + d**2 - r[j] ** 2) / (2 * r[k] * d), -1, 1))
        blocked.append((np.angle(c[j] - c[k]) - gam, 2 * gam))
    return blocked


def _polyline(chain, pts, edges, c, r, arc_step) -> np.ndarray:
    """Return the chain's polyline (complex); arcs as vertices of circumscribed polygons."""
    poly = [pts[chain[0]]]
    for u, v in zip(chain[:-1], chain[1:]):
        arc = edges.arc(u, v)
        if arc is not None:
            # vertices of the circumscribed polygon, so the polyline stays outside the disc
            k, a0, sw = arc
            steps = max(1, int(np.ceil(abs(sw) / arc_step)))
            delta = sw / steps
            mid = a0 + delta * (np.arange(steps) + 0.5)
            poly.extend(c[k] + r[k] / np.cos(delta / 2) * _unit(mid))
            poly.append(pts[v])
        else:
            poly.append(pts[v])
    return np.array(poly)
