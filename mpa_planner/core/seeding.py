"""Route seeding: an initial guess of the middle points from a shortest route.

The metaheuristic alone often settles in a longer homotopy class (a route
round the other side of an obstacle). The exact tangent-graph path
(:func:`~mpa_planner.core.shortest_path.shortest_path`) shows the best
route for up to ``max_obstacles`` circles; above that (maps), Dijkstra on an
8-connected grid of the free space does. N points at equal arc-length
fractions along it, refined briefly so the spline through them is feasible,
seed one MPA population.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .refine import refine_population
from .shortest_path import shortest_path
from .spatial import disc_box_cells

__all__ = ["route_points", "route_guess", "grid_route"]


def grid_route(scene, margin: float = 0.0, cells: int = 160) -> np.ndarray | None:
    """A shortest 8-connected route ``(K, 2)`` over a grid of the bounds, or None when there is none.

    A cell is blocked when its centre lies within an obstacle grown by ``margin``
    (start and goal cells stay free). Cost: O(cells^2 log cells) plus the obstacles' cells.
    """
    (x0, x1), (y0, y1) = scene.bounds
    h = max(x1 - x0, y1 - y0) / cells
    nx, ny = int(np.ceil((x1 - x0) / h)), int(np.ceil((y1 - y0) / h))
    obs = scene.obstacle_array
    blocked = np.zeros((ny, nx), dtype=bool)
    if len(obs):
        r = obs[:, 2] + margin
        own, ci, cj = disc_box_cells(obs[:, 0], obs[:, 1], r, x0, y0, h, nx, ny)
        inside = np.hypot(x0 + (ci + 0.5) * h - obs[own, 0], y0 + (cj + 0.5) * h - obs[own, 1]) < r[own]
        blocked[cj[inside], ci[inside]] = True

    def cell(p):
        return (min(ny - 1, max(0, int((p[1] - y0) / h))), min(nx - 1, max(0, int((p[0] - x0) / h))))

    s, g = cell(scene.start), cell(scene.goal)
    blocked[s] = blocked[g] = False
    free = ~blocked
    idx = np.arange(nx * ny).reshape(ny, nx)
    rows, cols, wts = [], [], []
    for dj, di, w in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, np.sqrt(2)), (1, -1, np.sqrt(2))):
        a = free[max(0, -dj):ny - max(0, dj), max(0, -di):nx - max(0, di)]
        b = free[max(0, dj):ny - max(0, -dj) or None, max(0, di):nx - max(0, -di) or None]
        ia = idx[max(0, -dj):ny - max(0, dj), max(0, -di):nx - max(0, di)]
        ib = idx[max(0, dj):ny - max(0, -dj) or None, max(0, di):nx - max(0, -di) or None]
        both = a & b
        rows.append(ia[both])
        cols.append(ib[both])
        wts.append(np.full(int(both.sum()), w * h))
    rows, cols, wts = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    graph = coo_matrix((wts, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=idx[s], return_predecessors=True)
    if not np.isfinite(dist[idx[g]]):
        return None
    chain = [int(idx[g])]
    while chain[-1] != idx[s]:
        chain.append(int(pred[chain[-1]]))
    chain = np.array(chain[::-1])
    pts = np.column_stack([x0 + (chain % nx + 0.5) * h, y0 + (chain // nx + 0.5) * h])
    pts[0], pts[-1] = scene.start, scene.goal
    return pts


def route_points(path: np.ndarray, num_middle_points: int) -> np.ndarray:
    """``(2N,)`` interleaved points at arc-length fractions ``k / (N + 1)`` of a polyline ``(K, 2)``."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    f = np.linspace(0.0, s[-1], num_middle_points + 2)[1:-1]
    return np.column_stack([np.interp(f, s, path[:, 0]), np.interp(f, s, path[:, 1])]).ravel()


def route_guess(cost, rng: np.random.Generator, *, refine_iterations: int = 50,
                max_obstacles: int = 200) -> np.ndarray | None:
    """A feasible-leaning guess ``(2N,)`` for ``cost`` (a PathCost), or None when there is no route."""
    scene = cost.scene
    if len(scene.obstacles) > max_obstacles:
        path = grid_route(scene, cost.margin)
    else:
        sp = shortest_path(scene, margin=cost.margin)
        path = sp.path if sp.reachable else None
    if path is None:
        return None
    x = np.clip(route_points(path, cost.num_middle_points), cost.lower, cost.upper)
    if refine_iterations:
        x = refine_population(cost, x[None, :], rng, iterations=refine_iterations, sigma0=0.002).x
    return x
