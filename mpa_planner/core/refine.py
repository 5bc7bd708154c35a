"""
Final local refinement: a vectorised (1 + lambda) evolution strategy.

Several starting points (e.g. the elites of several MPA populations) are
refined together: each iteration draws ``lam`` Gaussian perturbations of
every start, evaluates all of them in one call, keeps the best where it
improves, and grows (x1.5) or shrinks (x0.6) each start's step size on
success or failure. With more than ``WINDOW_POINTS`` middle points a
perturbation moves only a random run of ``WINDOW_POINTS`` consecutive ones
(a long path is mended where it is wrong without shaking it elsewhere).
Every draw comes from the caller's generator.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult

from .optimizers.common import stalled

__all__ = ["refine_population", "WINDOW_POINTS"]

#: above this many middle points a perturbation moves a run of this many consecutive ones
WINDOW_POINTS = 6


def refine_population(
    fun,
    starts: np.ndarray,
    rng: np.random.Generator,
    *,
    iterations: int = 60,
    lam: int = 8,
    sigma0: float = 0.02,
    callback=None,
    iteration_offset: int = 0,
    stall_iterations: int | None = None,
    stall_tol: float = 1e-4,
) -> OptimizeResult:
    """
    Refine ``starts`` ``(S, d)`` under ``fun(X (n, d)) -> (n,)`` within ``fun.lower/upper``.

    ``sigma0`` is the initial step as a fraction of each variable's range. ``stall_iterations``:
    when given, it ends once the best cost has improved by at most ``stall_tol`` of itself over
    that many iterations.
    Returns ``OptimizeResult`` with ``x``, ``fun``, ``nfev``, ``nit``, ``history``, ``status``.
    """
    x = np.array(starts, dtype=float, ndmin=2)
    lower, upper = fun.lower, fun.upper
    S, d = x.shape
    f = np.asarray(fun(x), dtype=float)
    nfev = S
    sigma = np.full(S, sigma0) * 1.0
    span = upper - lower
    history = np.empty(iterations)
    status, it = 0, -1
    for it in range(iterations):
        z = rng.standard_normal((S, lam, d))
        if d > 2 * WINDOW_POINTS:  # a run of points each
            first = 2 * rng.integers(0, d // 2 - WINDOW_POINTS + 1, size=(S, lam, 1))
            col = np.arange(d)[None, None, :]
            z *= (col >= first) & (col < first + 2 * WINDOW_POINTS)
        cand = x[:, None, :] + (sigma[:, None, None] * span) * z
        np.clip(cand, lower, upper, out=cand)
        fc = np.asarray(fun(cand.reshape(S * lam, d)), dtype=float).reshape(S, lam)
        nfev += S * lam
        j = np.argmin(fc, axis=1)
        fj = fc[np.arange(S), j]
        better = fj < f
        x[better] = cand[np.arange(S)[better], j[better]]
        f[better] = fj[better]
        sigma = np.where(better, sigma * 1.5, sigma * 0.6)
        sigma = np.clip(sigma, 1e-9, 0.5)
        b = int(np.argmin(f))
        history[it] = f[b]
        if callback is not None and callback(iteration_offset + it, float(f[b]), x[b].copy()):
            status = 1
            break
        if stalled(history, it, stall_iterations, stall_tol):
            break
    b = int(np.argmin(f))
    return OptimizeResult(
        x=x[b].copy(),
        fun=float(f[b]),
        nfev=nfev,
        nit=it + 1,
        history=history[: it + 1].copy(),
        status=status,
    )
