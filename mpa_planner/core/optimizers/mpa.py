"""
Marine Predators Algorithm (Faramarzi et al., 2020), population-vectorised.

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

Every phase's move is affine in the prey and the elite,
``prey' = a * elite + b * prey`` (elementwise), with ``a`` and ``b`` made of
that iteration's random draws only. So the draws, the Lévy steps, ``a``,
``b`` and the FADs jumps and eddy permutations are computed for a block of
iterations at once (:func:`move_coefficients`); an eddy is one product with
``I + c (E[perm1] - E[perm2])`` per population (up to 64 agents; beyond, two
row gathers). An iteration then costs about fifteen small array operations
besides its two evaluations.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.optimize import OptimizeResult

from .common import check_common, initial_population, stalled

__all__ = ["minimize_mpa", "levy_steps", "move_coefficients"]

_BLOCK_ELEMENTS = 1 << 16  # numbers per pre-drawn array (512 kB)
_EDDY_MATMUL_MAX = 64  # eddies as one (n x n) product per population up to this many agents


def _mantegna_sigma(beta: float) -> float:
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return (num / den) ** (1.0 / beta)


def levy_steps(rng: np.random.Generator, shape, beta: float = 1.5) -> np.ndarray:
    """
    Lévy-stable steps by Mantegna's method.

    ``u / |v|^(1/beta)``, ``u ~ N(0, sigma_u^2)``, ``v ~ N(0, 1)``.
    """
    u = rng.standard_normal(shape) * _mantegna_sigma(beta)
    v = rng.standard_normal(shape)
    return u / np.abs(v) ** (1.0 / beta)


def _phases(T: int) -> np.ndarray:
    """Return the reference's phase (1, 2 or 3) of each iteration ``0 .. T-1``."""
    it = np.arange(T)
    ph = np.full(T, 3)
    ph[it < T / 3.0] = 1
    ph[(it > T / 3.0) & (it < 2.0 * T / 3.0)] = 2
    return ph


def move_coefficients(phase: int, p: float, cf, r, rb, rl, half: int, overwrite: bool = False):
    """
    Return ``(a, b)`` ``(..., n, d)``: ``prey' = a * elite + b * prey`` in a phase (Eqs 4-6).

    ``r``, ``rb``, ``rl``: uniform, Brownian and Lévy draws ``(..., k, d)`` for the
    agents that use them (the agent axis second last): phase 1 all ``n`` agents
    use ``r`` and ``rb``; phase 2 the first ``half`` use ``r`` and ``rl`` and the
    rest ``rb``; phase 3 all use ``rl``. ``cf`` broadcasts against them;
    ``overwrite``: the draws' arrays may be reused for the result. The
    reference's steps:

    - phase 1: ``prey + p r (rb (elite - rb prey))``
    - phase 2, first half: ``prey + p r (rl (elite - rl prey))``;
      second half: ``elite + p cf (rb (rb elite - prey))``
    - phase 3: ``elite + p cf (rl (rl elite - prey))``
    """
    if phase == 1:  # a = p r rb, b = 1 - p r rb^2
        a = np.multiply(r, p, out=r if overwrite else None)
        a *= rb
        b = np.multiply(a, rb, out=rb if overwrite else None)
        np.subtract(1.0, b, out=b)
        return a, b
    pc = p * np.asarray(cf)
    if phase == 3:  # a = 1 + p cf rl^2, b = -p cf rl
        a = np.multiply(rl, rl)
        a *= pc
        a += 1.0
        return a, np.multiply(rl, -pc, out=rl if overwrite else None)
    shape = r.shape[:-2] + (r.shape[-2] + rb.shape[-2], r.shape[-1])
    a, b = np.empty(shape), np.empty(shape)
    a1, b1, a2, b2 = a[..., :half, :], b[..., :half, :], a[..., half:, :], b[..., half:, :]
    np.multiply(r, p, out=a1)  # first half as phase 1 with rl
    a1 *= rl
    np.multiply(a1, rl, out=b1)
    np.subtract(1.0, b1, out=b1)
    np.multiply(rb, -pc, out=b2)  # second half as phase 3 with rb
    np.multiply(rb, rb, out=a2)
    a2 *= pc
    a2 += 1.0
    return a, b


def _blocks(T: int, per_iteration: int):
    """Return runs ``(i0, i1, phase)``, at most ``_BLOCK_ELEMENTS / per_iteration`` long."""
    size = max(1, _BLOCK_ELEMENTS // max(per_iteration, 1))
    ph = _phases(T)
    edges = np.concatenate([[0], np.flatnonzero(np.diff(ph)) + 1, [T]])
    for a, b in zip(edges[:-1].tolist(), edges[1:].tolist()):
        for i0 in range(a, b, size):
            yield i0, min(i0 + size, b), int(ph[a])


def minimize_mpa(
    fun: Callable[[np.ndarray], np.ndarray],
    lower,
    upper,
    *,
    num_agents: int = 25,
    max_iterations: int = 500,
    seed=None,
    fads: float = 0.2,
    p: float = 0.5,
    levy_beta: float = 1.5,
    levy_scale: float = 0.05,
    variant: str = "original",
    num_populations: int = 1,
    independent: bool = False,
    init="uniform",
    callback=None,
    stall_iterations: int | None = None,
    stall_tol: float = 1e-4,
) -> OptimizeResult:
    """
    Minimise a vectorised ``fun(X (n, d)) -> (n,)`` over the box ``[lower, upper]``.

    ``seed``: int, ``None`` (fresh entropy, recorded) or a ``numpy.random.Generator``.
    ``independent``: each of the ``num_populations`` populations is its own problem (``fun``'s
    rows ``s n .. s n + n - 1`` are population ``s``'s agents, e.g. a
    :class:`~mpa_planner.core.window_stack.WindowStack`): the history, the stall and the
    callback follow the sum of the populations' best costs, the callback gets their best
    positions ``(S, d)``, and ``x`` / ``fun`` are those ``(S, d)`` / ``(S,)``; it has stalled
    once every population has.
    ``init``: ``"uniform"`` (paper Eq. 3), ``"lhs"`` (see
    :func:`initial_population`) or an array ``(num_populations * num_agents, d)``.
    ``callback(it, best_fun, best_x)`` is called after every iteration; a true
    return value stops the run (``result.status == 1``).
    ``stall_iterations``: when given, the run ends (converged, ``status == 0``) once the best cost
    has improved by at most ``stall_tol`` of itself over that many iterations (None: never).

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
    stall = None if stall_iterations is None else int(stall_iterations)
    if stall is not None and stall < 1:
        raise ValueError(f"stall_iterations={stall_iterations!r}: must be >= 1 or None")
    memory = variant == "original"
    prey = initial_population(init, S * n, lower, upper, rng).reshape(S, n, d)
    span = upper - lower
    sigma = levy_scale * _mantegna_sigma(levy_beta)
    inv_beta = 1.0 / levy_beta
    half = n // 2  # reference: agent i (1-based) > n/2
    top_fit = np.full(S, np.inf)
    top_pos = prey[:, 0, :].copy()
    elite = top_pos[:, None, :]  # (S, 1, d) view
    history = np.empty(T)
    per = np.empty((T, S)) if independent else None  # independent: each population's best
    rows = np.arange(S)
    offsets = (rows * n)[:, None]  # flat index of each population's agent 0
    by_matmul = n <= _EDDY_MATMUL_MAX

    def evaluate(P):
        """Clip ``P`` (in place), evaluate it, update the top predators; fitness ``(S, n, 1)``."""
        np.maximum(P, lower, out=P)
        np.minimum(P, upper, out=P)
        f = fun(P.reshape(S * n, d))
        if type(f) is not np.ndarray or f.dtype != np.float64:
            f = np.asarray(f, dtype=float)
        if S == 1:
            j = f.argmin()
            fj = f[j]
            if fj < top_fit[0]:
                top_fit[0] = fj
                top_pos[0] = P[0, j]
            return f.reshape(1, n, 1)
        f = f.reshape(S, n)
        j = np.argmin(f, axis=1)
        fj = f[rows, j]
        better = fj < top_fit
        if better.any():
            top_fit[better] = fj[better]
            top_pos[better] = P[rows[better], j[better]]
        return f[:, :, None]

    status, message, it, done = 0, "maximum number of iterations reached", 0, 0
    g_buf = None  # eddy matrices, reused by the blocks
    fit_old = prey_old = None
    stop = False
    for i0, i1, phase in _blocks(T, S * n * (max(d, n) if memory and by_matmul else d)):
        L = i1 - i0
        its = np.arange(i0, i1, dtype=float)
        cf_it = (1.0 - its / T) ** (2.0 * its / T)  # (L,)
        cf = cf_it[:, None, None, None]
        # only the draws a phase uses: R and R_B in phase 1; R and R_L for the first
        # half, R_B for the second in phase 2; R_L in phase 3
        nl = 0 if phase == 1 else (half if phase == 2 else n)  # agents with Levy steps
        r = rng.random((L, S, n if phase == 1 else half, d)) if phase < 3 else None
        rb = rng.standard_normal((L, S, n - nl, d)) if phase < 3 else None
        rl = None
        if nl:
            normal = rng.standard_normal((2, L, S, nl, d))
            rl = normal[0]
            rl *= sigma
            rl /= np.abs(normal[1]) ** inv_beta
        a, b = move_coefficients(phase, p, cf, r, rb, rl, half, overwrite=True)
        if memory:
            # FADs, per iteration and population: a jump (probability FADs) or an eddy,
            # prey + c (prey[perm1] - prey[perm2]); c = 0 where the population jumps
            extra = rng.random((L, S, 2 + 2 * n))
            jumps = extra[:, :, 0] < fads  # (L, S)
            coef = np.where(jumps, 0.0, fads * (1.0 - extra[:, :, 1]) + extra[:, :, 1])
            perm = np.argsort(extra[:, :, 2:].reshape(L, S, 2, n), axis=-1)  # (L, S, 2, n)
            if by_matmul:
                # G = I + c (E[perm1] - E[perm2]) with E[p] @ prey = prey[p]: an eddy is one
                # product
                if g_buf is None or len(g_buf) < L:
                    g_buf = np.empty((L, S, n, n))
                G = g_buf[:L]
                G.fill(0.0)
                flat_g = G.reshape(-1)
                base = np.arange(L * S * n) * n
                c_rep = np.repeat(coef.ravel(), n)
                flat_g[base + perm[:, :, 0].ravel()] = c_rep
                flat_g[base + perm[:, :, 1].ravel()] -= c_rep
                flat_g[base + np.tile(np.arange(n), L * S)] += 1.0
            else:
                c_rows = np.repeat(coef, n, axis=1)[:, :, None]  # (L, S n, 1)
                pairs = (perm + offsets[None, :, None]).transpose(0, 2, 1, 3).reshape(L, 2 * S * n)
            jl, js = np.nonzero(jumps)
            u = rng.random((2, len(jl), n, d))
            jump_v = cf_it[jl][:, None, None] * ((lower + u[1] * span) * (u[0] < fads))
            jump_at = {}
            for k, (l_, s_) in enumerate(zip(jl.tolist(), js.tolist())):
                jump_at.setdefault(l_, []).append((s_, k))
        a_, b_ = list(a), list(b)  # per-iteration views
        G_ = list(G) if memory and by_matmul else None
        for j in range(L):
            it = i0 + j
            fitness = evaluate(prey)
            if memory:
                if it == 0:
                    fit_old, prey_old = fitness, prey
                prey = np.where(fit_old < fitness, prey_old, prey)
                fit_old = np.minimum(fit_old, fitness)
                prey_old = prey
            prey = b_[j] * prey
            prey += a_[j] * elite
            fitness = evaluate(prey)
            if memory:
                prey = np.where(fit_old < fitness, prey_old, prey)
                fit_old = np.minimum(fit_old, fitness)
                prey_old = prey
                if by_matmul:
                    prey = G_[j] @ prey
                else:
                    flat = prey.reshape(S * n, d)
                    both = flat.take(pairs[j], axis=0)  # [perm1 | perm2] rows
                    swirl = both[: S * n] - both[S * n:]
                    swirl *= c_rows[j]
                    prey = (flat + swirl).reshape(S, n, d)
                if j in jump_at:
                    for s_, k in jump_at[j]:
                        prey[s_] += jump_v[k]
            done = it + 1
            if independent:
                per[it] = top_fit
                history[it] = top_fit.sum()
                seen = top_pos.copy()
            else:
                best = int(np.argmin(top_fit)) if S > 1 else 0
                history[it] = top_fit[best]
                seen = top_pos[best].copy()
            if callback is not None and callback(it, float(history[it]), seen):
                status, message, stop = 1, "stopped by callback", True
                break
            if stalled(per if independent else history, it, stall, stall_tol):
                message = (f"converged: the best cost improved by at most {stall_tol:g} of itself "
                           f"in {stall} iterations")
                stop = True
                break
        if stop:
            break
    nfev = 2 * S * n * done
    nit = it + 1
    best = int(np.argmin(top_fit))
    return OptimizeResult(
        x=top_pos.copy() if independent else top_pos[best].copy(),
        fun=top_fit.copy() if independent else float(top_fit[best]),
        nit=nit,
        nfev=nfev,
        history=history[:nit].copy(),
        seed=seed_used,
        status=status,
        message=message,
        success=bool(np.isfinite(top_fit).all() if independent else np.isfinite(top_fit[best])),
        population=prey.reshape(S * n, d),
        population_best=top_pos.copy(),
        population_best_fun=top_fit.copy(),
    )
