"""
Final local refinement: a vectorised (1 + lambda) evolution strategy.

Several starting points (e.g. the elites of several MPA populations) are
refined together: each iteration draws ``lam`` Gaussian perturbations of
every start, evaluates all of them in one call, keeps the best where it
improves, and grows (x1.5) or shrinks (x0.6) each start's step size on
success or failure. With more than ``WINDOW_POINTS`` middle points a
perturbation moves only a random run of ``WINDOW_POINTS`` consecutive ones
(a long path is mended where it is wrong without shaking it elsewhere).
Where the cost of independent starts has a ``gradient(X (S, d), which) -> (S, d)``
(a stack of windows, :class:`~mpa_planner.core.window_stack.WindowStack`), a start's
candidates are ``LINE_CANDIDATES`` steps down it instead (and ``GAUSSIAN_WITH_GRADIENT``
Gaussian ones), each ``LINE_RATIO`` times shorter than the one before, their scale following
the best of them (a line search in the same one evaluation): on a 512 x 512 maze a window then
stalls in about a third of the iterations, at a shorter curve. Every draw comes from the
caller's generator.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult

from .optimizers.common import stalled, stalled_each

__all__ = ["refine_population", "WINDOW_POINTS"]

#: above this many middle points a perturbation moves a run of this many consecutive ones
WINDOW_POINTS = 6
#: candidates of a start that step down its cost's gradient (when the cost has one)
LINE_CANDIDATES = 4
#: ... each this many times shorter than the one before
LINE_RATIO = 4.0
#: Gaussian candidates a start keeps beside them where there is a gradient (on the MovingAI maps
#: none of the four there were won an iteration: 0 of ~2,600 wins on three pairs)
GAUSSIAN_WITH_GRADIENT = 0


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
    independent: bool = False,
) -> OptimizeResult:
    """
    Refine ``starts`` ``(S, d)`` under ``fun(X (n, d)) -> (n,)`` within ``fun.lower/upper``.

    ``sigma0`` is the initial step as a fraction of each variable's range. ``stall_iterations``:
    when given, it ends once the best cost has improved by at most ``stall_tol`` of itself over
    that many iterations. ``independent``: each start is its own problem, ``fun(X, which)``
    evaluating rows ``s k .. s k + k - 1`` by start ``which[s]``'s problem (e.g. a
    :class:`~mpa_planner.core.window_stack.WindowStack`); each start ends once it has stalled,
    the history and the callback follow the sum of the starts' costs, the callback gets all of
    them ``(S, d)``, and ``x`` / ``fun`` are those ``(S, d)`` / ``(S,)``.
    Returns ``OptimizeResult`` with ``x``, ``fun``, ``nfev``, ``nit``, ``history``, ``status``.
    """
    x = np.array(starts, dtype=float, ndmin=2)
    if independent:
        return _refine_each(fun, x, rng, iterations, lam, sigma0, callback, iteration_offset,
                            stall_iterations, stall_tol)
    lower, upper = fun.lower, fun.upper
    S, d = x.shape
    f = np.asarray(fun(x), dtype=float)
    nfev = S
    sigma = np.full(S, sigma0) * 1.0
    span = upper - lower
    history = np.empty(iterations)
    status, it = 0, -1
    for it in range(iterations):
        cand = _candidates(x, sigma, span, lower, upper, lam, rng)
        fc = np.asarray(fun(cand.reshape(S * lam, d)), dtype=float).reshape(S, lam)
        nfev += S * lam
        _keep_best(x, f, sigma, cand, fc, np.arange(S))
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


def _refine_each(fun, x, rng, iterations, lam, sigma0, callback, iteration_offset,
                 stall_iterations, stall_tol) -> OptimizeResult:
    """
    :func:`refine_population` of ``independent`` starts: each ends once it has stalled.

    ``fun(X (s k, d), which (s,)) -> (s k,)`` evaluates the rows of starts ``which`` (``k`` each);
    a start that has stalled is no longer perturbed nor evaluated.
    """
    lower, upper = fun.lower, fun.upper
    S, d = x.shape
    f = np.asarray(fun(x, np.arange(S)), dtype=float)
    nfev = S
    sigma = np.full(S, float(sigma0))
    span = upper - lower
    history = np.empty(iterations)
    per = np.empty((iterations, S))  # each start's cost after each iteration
    live = np.arange(S)
    gradient = getattr(fun, "gradient", None) if LINE_CANDIDATES else None
    steps = np.full(S, float(sigma0) * float(span.max()))  # the gradient steps' scale, m
    grads, stale = np.zeros((S, d)), np.ones(S, dtype=bool)  # each start's, where it was
    status, it = 0, -1
    for it in range(iterations):
        xl = x[live]
        g = None
        if gradient is not None:
            new = live[stale[live]]  # the starts that moved since their gradient was taken
            got = gradient(x[new], new) if len(new) else grads[new]
            if got is None:  # (the cost has none here: Gaussian steps from now on)
                gradient = None
            else:
                grads[new], stale[new] = got, False
                g = grads[live]
        if g is None:
            cand = _candidates(xl, sigma[live], span, lower, upper, lam, rng)
        else:  # the line's steps, and GAUSSIAN_WITH_GRADIENT Gaussian ones before them
            k = GAUSSIAN_WITH_GRADIENT + LINE_CANDIDATES
            cand = np.empty((len(live), k, d))
            if GAUSSIAN_WITH_GRADIENT:
                cand[:, :GAUSSIAN_WITH_GRADIENT] = _candidates(
                    xl, sigma[live], span, lower, upper, GAUSSIAN_WITH_GRADIENT, rng)
            _line_candidates(cand, xl, g, steps[live], lower, upper)
        k = cand.shape[1]
        fc = np.asarray(fun(cand.reshape(len(live) * k, d), live),
                        dtype=float).reshape(len(live), k)
        nfev += len(live) * k
        if g is not None:
            _line_steps(steps, fc, f, live)
            before = f[live].copy()
        _keep_best(x, f, sigma, cand, fc, live)
        if g is not None:
            stale[live[f[live] < before]] = True
        per[it] = f
        history[it] = f.sum()
        if callback is not None and callback(iteration_offset + it, float(history[it]),
                                             x.copy()):
            status = 1
            break
        if stall_iterations is not None and it >= stall_iterations:
            live = live[~stalled_each(f[live], per[it - stall_iterations, live], stall_tol)]
            if not len(live):
                break
    return OptimizeResult(x=x.copy(), fun=f.copy(), nfev=nfev, nit=it + 1,
                          history=history[: it + 1].copy(), status=status)


def _candidates(x, sigma, span, lower, upper, lam, rng):
    """Return ``lam`` Gaussian perturbations ``(S, lam, d)`` of each start of ``x`` ``(S, d)``."""
    S, d = x.shape
    z = rng.standard_normal((S, lam, d))
    if d > 2 * WINDOW_POINTS:  # a run of points each
        first = 2 * rng.integers(0, d // 2 - WINDOW_POINTS + 1, size=(S, lam, 1))
        col = np.arange(d)[None, None, :]
        z *= (col >= first) & (col < first + 2 * WINDOW_POINTS)
    cand = x[:, None, :] + (sigma[:, None, None] * span) * z
    np.clip(cand, lower, upper, out=cand)
    return cand


def _line_candidates(cand, x, g, steps, lower, upper) -> None:
    """
    Make the last LINE_CANDIDATES of each start's candidates steps down its gradient.

    ``cand`` ``(S, lam, d)`` in place; ``x`` ``(S, d)``, ``g`` ``(S, d)`` their gradients,
    ``steps`` ``(S,)`` (m): the longest step, the others LINE_RATIO times shorter each.
    """
    norm = np.sqrt((g * g).sum(axis=1))
    u = -g / np.where(norm > 0, norm, np.inf)[:, None]
    a = steps[:, None] * LINE_RATIO ** -np.arange(LINE_CANDIDATES)[None, :]  # (S, c)
    cand[:, -LINE_CANDIDATES:] = np.clip(x[:, None, :] + a[:, :, None] * u[:, None, :],
                                         lower, upper)


def _line_steps(steps, fc, f, rows) -> None:
    """Adapt the gradient steps of starts ``rows`` to the best of their line's candidates."""
    line = fc[:, -LINE_CANDIDATES:]
    j = np.argmin(line, axis=1)
    won = line[np.arange(len(rows)), j] < f[rows]
    s = steps[rows] * LINE_RATIO ** -j.astype(float)  # the step that won
    grown = np.where(j == 0, s * LINE_RATIO ** 0.5, s)  # the longest won: longer next time
    steps[rows] = np.clip(np.where(won, grown, steps[rows] / LINE_RATIO ** LINE_CANDIDATES),
                          1e-9, None)


def _keep_best(x, f, sigma, cand, fc, rows) -> None:
    """Move starts ``rows`` of ``x`` / ``f`` to their best candidate where it is better; steps."""
    j = np.argmin(fc, axis=1)
    fj = fc[np.arange(len(rows)), j]
    better = fj < f[rows]
    x[rows[better]] = cand[np.arange(len(rows))[better], j[better]]
    f[rows[better]] = fj[better]
    sigma[rows] = np.clip(np.where(better, sigma[rows] * 1.5, sigma[rows] * 0.6), 1e-9, 0.5)
