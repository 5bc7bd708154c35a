"""Marine Predators Algorithm (Faramarzi et al., 2020), population-vectorised.

Follows the authors' reference implementation step by step:

1. clip to the bounds, evaluate, update the top predator;
2. marine memory: an agent keeps its previous position where the new one is
   worse (reset at the first iteration, as the reference does);
3. move every agent by its phase (paper Eqs 4-6), with ``CF = (1 - it/T)^(2 it/T)``,
   Brownian steps ``R_B ~ N(0, 1)``, Lévy steps ``R_L = 0.05 * Levy(1.5)``
   (Mantegna), ``P = 0.5`` and uniform ``R``; phase 1 while ``it < T/3``,
   phase 2 while ``T/3 < it < 2T/3`` (first half of the population Lévy,
   second half Brownian around the elite), phase 3 after;
4. clip, evaluate, update the top predator, marine memory;
5. eddy formation / FADs effect (``FADs = 0.2``).

So each iteration evaluates the population twice. ``variant="simplified"``
drops the memory and FADs steps (the seed paper's description).

``num_populations`` > 1 advances several independent populations together
(each with its own elite) in the same array operations.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.optimize import OptimizeResult

from .common import check_common, initial_population

__all__ = ["minimize_mpa", "levy_steps"]


def _mantegna_sigma(beta: float) -> float:
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return (num / den) ** (1.0 / beta)


def levy_steps(rng: np.random.Generator, shape, beta: float = 1.5) -> np.ndarray:
    """Lévy-stable steps by Mantegna's method: ``u / |v|^(1/beta)``, ``u ~ N(0, sigma_u^2)``, ``v ~ N(0, 1)``."""
    u = rng.standard_normal(shape) * _mantegna_sigma(beta)
    v = rng.standard_normal(shape)
    return u / np.abs(v) ** (1.0 / beta)


def minimize_mpa(fun: Callable[[np.ndarray], np.ndarray], lower, upper, *, num_agents: int = 25,
                 max_iterations: int = 500, seed=None, fads: float = 0.2, p: float = 0.5,
                 levy_beta: float = 1.5, levy_scale: float = 0.05, variant: str = "original",
                 num_populations: int = 1, init="uniform", callback=None) -> OptimizeResult:
    """Minimise a vectorised ``fun(X (n, d)) -> (n,)`` over the box ``[lower, upper]``.

    ``seed``: int, ``None`` (fresh entropy, recorded) or a ``numpy.random.Generator``.
    ``init``: ``"uniform"`` (paper Eq. 3), ``"lhs"`` (see
    :func:`initial_population`) or an array ``(num_populations * num_agents, d)``.
    ``callback(it, best_fun, best_x)`` is called after every iteration; a true
    return value stops the run (``result.status == 1``).

    Returns a ``scipy.optimize.OptimizeResult`` with ``x`` ``(d,)``, ``fun``,
    ``nit``, ``nfev``, ``history`` ``(nit,)`` (best cost after each iteration),
    ``seed``, ``status``, ``message``, ``success`` and ``population`` ``(S*n, d)``.
    """
    lower, upper, rng, seed_used = check_common(lower, upper, seed)
    if variant not in ("original", "simplified"):
        raise ValueError(f"variant={variant!r}: must be 'original' or 'simplified'")
    n, T, S = int(num_agents), int(max_iterations), int(num_populations)
    if n < 2:
        raise ValueError(f"num_agents={num_agents!r}: must be >= 2")
    if T < 1:
        raise ValueError(f"max_iterations={max_iterations!r}: must be >= 1")
    if S < 1:
        raise ValueError(f"num_populations={num_populations!r}: must be >= 1")
    d = lower.size
    memory = variant == "original"
    prey = initial_population(init, S * n, lower, upper, rng).reshape(S, n, d)
    span = upper - lower
    second_half = ((np.arange(n) + 1) > n / 2.0)[None, :, None]      # reference's i > n/2
    sigma_u = _mantegna_sigma(levy_beta)
    inv_beta = 1.0 / levy_beta
    top_fit = np.full(S, np.inf)
    top_pos = prey[:, 0, :].copy()
    history = np.empty(T)
    nfev = 0
    rows = np.arange(S)

    def evaluate(P):
        nonlocal nfev
        np.maximum(P, lower, out=P)
        np.minimum(P, upper, out=P)
        f = np.asarray(fun(P.reshape(S * n, d)), dtype=float).reshape(S, n)
        nfev += S * n
        if S == 1:
            j = int(f[0].argmin())
            if f[0, j] < top_fit[0]:
                top_fit[0] = f[0, j]
                top_pos[0] = P[0, j]
            return f
        j = np.argmin(f, axis=1)
        fj = f[rows, j]
        better = fj < top_fit
        if better.any():
            top_fit[better] = fj[better]
            top_pos[better] = P[rows[better], j[better]]
        return f

    fit_old = prey_old = None

    def remember(prey, fitness, it):
        """Marine memory: an agent keeps its previous position where the new one is worse
        (the reference resets the memory at the first iteration)."""
        nonlocal fit_old, prey_old
        if it == 0:
            fit_old, prey_old = fitness, prey
        keep = fit_old < fitness
        if keep.any():
            prey = np.where(keep[:, :, None], prey_old, prey)
            fitness = np.where(keep, fit_old, fitness)
        fit_old, prey_old = fitness, prey
        return prey, fitness

    shape = (S, n, d)
    sel = rows[:, None]
    phase1_end, phase2_end = T / 3.0, 2.0 * T / 3.0
    status, message, it = 0, "maximum number of iterations reached", 0
    for it in range(T):
        fitness = evaluate(prey)
        if memory:
            prey, fitness = remember(prey, fitness, it)
        elite = top_pos[:, None, :]
        cf = (1.0 - it / T) ** (2.0 * it / T)
        # All of this iteration's normal and uniform draws in two calls.
        uniform = rng.random((3,) + shape)
        r = uniform[0]
        if it < phase1_end:                                           # phase 1: Brownian exploration
            rb = rng.standard_normal(shape)
            prey = prey + p * r * (rb * (elite - rb * prey))
        elif phase1_end < it < phase2_end:                            # phase 2: half Lévy, half Brownian
            normal = rng.standard_normal((3,) + shape)
            rb = normal[0]
            rl = levy_scale * sigma_u * normal[1] / np.abs(normal[2]) ** inv_beta
            first = prey + p * r * (rl * (elite - rl * prey))
            second = elite + p * cf * (rb * (rb * elite - prey))
            prey = np.where(second_half, second, first)
        else:                                                         # phase 3: Lévy exploitation
            normal = rng.standard_normal((2,) + shape)
            rl = levy_scale * sigma_u * normal[0] / np.abs(normal[1]) ** inv_beta
            prey = elite + p * cf * (rl * (rl * elite - prey))
        fitness = evaluate(prey)
        if memory:
            prey, fitness = remember(prey, fitness, it)
            # Eddy formation and FADs effect, one branch draw per population.
            extra = rng.random((S, 2 * n + 2))
            use_fads = extra[:, 0] < fads
            if use_fads.all():
                prey = prey + cf * ((lower + uniform[2] * span) * (uniform[1] < fads))
            else:
                rr = extra[:, 1, None, None]
                perm1 = np.argsort(extra[:, 2:2 + n], axis=1)
                perm2 = np.argsort(extra[:, 2 + n:], axis=1)
                swirl = (fads * (1.0 - rr) + rr) * (prey[sel, perm1] - prey[sel, perm2])
                if use_fads.any():
                    jump = cf * ((lower + uniform[2] * span) * (uniform[1] < fads))
                    swirl = np.where(use_fads[:, None, None], jump, swirl)
                prey = prey + swirl
        best = int(np.argmin(top_fit)) if S > 1 else 0
        history[it] = top_fit[best]
        if callback is not None and callback(it, float(top_fit[best]), top_pos[best].copy()):
            status, message = 1, "stopped by callback"
            break
    nit = it + 1
    best = int(np.argmin(top_fit))
    return OptimizeResult(
        x=top_pos[best].copy(), fun=float(top_fit[best]), nit=nit, nfev=nfev,
        history=history[:nit].copy(), seed=seed_used, status=status, message=message,
        success=bool(np.isfinite(top_fit[best])), population=prey.reshape(S * n, d),
        population_best=top_pos.copy(), population_best_fun=top_fit.copy())
