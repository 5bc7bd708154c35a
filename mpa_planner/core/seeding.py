"""Route seeding: an initial guess of the middle points from the exact shortest path.

The metaheuristic alone often settles in a longer homotopy class (a route
round the other side of an obstacle). The exact tangent-graph path
(:func:`~mpa_planner.core.shortest_path.shortest_path`) shows the best
route; N points at equal arc-length fractions along it, refined briefly so
the spline through them is feasible, seed one MPA population.
"""
from __future__ import annotations

import numpy as np

from .refine import refine_population
from .shortest_path import shortest_path

__all__ = ["route_points", "route_guess"]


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
        return None
    sp = shortest_path(scene, margin=cost.margin)
    if not sp.reachable:
        return None
    x = np.clip(route_points(sp.path, cost.num_middle_points), cost.lower, cost.upper)
    if refine_iterations:
        x = refine_population(cost, x[None, :], rng, iterations=refine_iterations, sigma0=0.002).x
    return x
