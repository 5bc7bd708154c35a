"""
Particle swarm optimisation, the paper's baseline (simulation 3), vectorised.

Inertia ``w = 1`` damped by ``0.98`` each iteration, ``c1 = c2 = 1.5``,
velocity limited to ``alpha = 0.1`` of each variable's range, velocity
mirrored where a position leaves the bounds, then positions clipped.
One evaluation of the swarm to start and one per iteration.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.optimize import OptimizeResult

from .common import check_common, initial_population

__all__ = ["minimize_pso"]


def minimize_pso(
    fun: Callable[[np.ndarray], np.ndarray],
    lower,
    upper,
    *,
    num_agents: int = 25,
    max_iterations: int = 500,
    seed=None,
    inertia: float = 1.0,
    inertia_damping: float = 0.98,
    c1: float = 1.5,
    c2: float = 1.5,
    alpha: float = 0.1,
    init="uniform",
    callback=None,
) -> OptimizeResult:
    """
    Minimise a vectorised ``fun(X (n, d)) -> (n,)`` over ``[lower, upper]``.

    See :func:`minimize_mpa`.
    """
    lower, upper, rng, seed_used = check_common(lower, upper, seed)
    n, T = int(num_agents), int(max_iterations)
    if n < 1:
        raise ValueError(f"num_agents={num_agents!r}: must be >= 1")
    if T < 1:
        raise ValueError(f"max_iterations={max_iterations!r}: must be >= 1")
    d = lower.size
    vmax = alpha * (upper - lower)
    pos = initial_population(init, n, lower, upper, rng)
    vel = np.zeros((n, d))
    f = np.asarray(fun(pos), dtype=float)
    nfev = n
    pbest, pbest_f = pos.copy(), f.copy()
    j = int(np.argmin(f))
    gbest, gbest_f = pos[j].copy(), float(f[j])
    w = float(inertia)
    history = np.empty(T)
    status, message, it = 0, "maximum number of iterations reached", 0
    for it in range(T):
        r1 = rng.random((n, d))
        r2 = rng.random((n, d))
        vel = w * vel + c1 * r1 * (pbest - pos) + c2 * r2 * (gbest - pos)
        np.clip(vel, -vmax, vmax, out=vel)
        pos = pos + vel
        out = (pos < lower) | (pos > upper)
        vel[out] = -vel[out]
        np.clip(pos, lower, upper, out=pos)
        f = np.asarray(fun(pos), dtype=float)
        nfev += n
        better = f < pbest_f
        pbest[better] = pos[better]
        pbest_f[better] = f[better]
        j = int(np.argmin(pbest_f))
        if pbest_f[j] < gbest_f:
            gbest, gbest_f = pbest[j].copy(), float(pbest_f[j])
        w *= inertia_damping
        history[it] = gbest_f
        if callback is not None and callback(it, gbest_f, gbest.copy()):
            status, message = 1, "stopped by callback"
            break
    nit = it + 1
    return OptimizeResult(
        x=gbest,
        fun=gbest_f,
        nit=nit,
        nfev=nfev,
        history=history[:nit].copy(),
        seed=seed_used,
        status=status,
        message=message,
        success=bool(np.isfinite(gbest_f)),
        population=pos,
    )
