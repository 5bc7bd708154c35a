"""
One run of an optimiser from a seeded population, then the final vectorised refinement.

:func:`optimise` seeds the first population around a guess (the route's), runs the optimiser of
:data:`~mpa_planner.core.optimizers.OPTIMIZERS` on a cost, and polishes the best agents with
:func:`~mpa_planner.core.refine.refine_population`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .optimizers import OPTIMIZERS
from .optimizers.common import initial_population
from .refine import refine_population
from .result import PlanStatus

__all__ = ["Run", "optimise", "optimise_stack", "GRID_STALL_ITERATIONS"]

#: initial step of the final refinement, as a fraction of the bounds
REFINE_SIGMA = 0.002
#: on a grid route (the default preset) the optimiser and the refinement end once the best cost
#: has improved by at most GRID_STALL_TOL of itself in GRID_STALL_ITERATIONS iterations: the
#: route's seed is within a fraction of a percent of the result there (measured on Nav2
#: costmaps: 0.003-0.15 %), and the rest of the budget bought nothing; 5 iterations (8 before)
#: made plans on Nav2 costmaps 15-23 % faster (median per pair, 30 pairs each of
#: turtlebot3_world, depot and the warehouse) for +0.02-0.05 % of length
GRID_STALL_ITERATIONS = 5
GRID_STALL_TOL = 1e-4
#: spread of the seeded population around the route guess, as a fraction of the bounds
SEED_NOISE = 0.01
#: ... on a grid route (a map, or many circles), where a curve through many points in narrow
#: passages only survives small moves; there the one population is the seeded one (agents spread
#: over a whole map are never feasible and cost evaluations in every wall they cross)
GRID_SEED_NOISE = 0.001


@dataclass
class Run:
    """What :func:`optimise` found: best ``x`` ``(dim,)``, the best cost after each iteration."""

    x: np.ndarray
    history: np.ndarray
    nfev: int
    status: PlanStatus
    message: str
    options: dict  # the options the optimiser ran with (its seeded "init" included)


def optimise(cost, algorithm, opts, agents, iterations, rng, guess, on_grid, refine, callback,
             stall=None, refine_callback=None, stall_tol=None) -> Run:
    """
    One run of the optimiser ``algorithm`` and the final refinement on ``cost``.

    The first population is seeded around ``guess`` (when given; ``on_grid``: a grid route's,
    seeded tighter). ``stall``: iterations without progress (``stall_tol`` of the cost, None:
    GRID_STALL_TOL) that end the optimiser and the refinement (None: they run their budget).
    ``refine_callback``: the refinement's own callback, which also runs after the optimiser's
    ``callback`` stopped it (a window's time share); None: the refinement takes ``callback`` and
    runs only after a whole run.
    """
    opts = dict(opts)
    stall_tol = GRID_STALL_TOL if stall_tol is None else stall_tol
    if guess is not None:
        opts["init"] = _seeded_population(cost, algorithm, opts, agents, rng, guess, on_grid)
    spec = OPTIMIZERS[algorithm]
    if spec.stalls and stall is not None:
        opts.update(stall_iterations=stall, stall_tol=stall_tol)
    res = spec.minimize(cost, cost.lower, cost.upper, num_agents=agents,
                        max_iterations=iterations, seed=rng, callback=callback, **opts)
    x, history, nfev = res.x, res.history, res.nfev
    status = PlanStatus.STOPPED if res.status == 1 else PlanStatus.OK
    if refine and (status == PlanStatus.OK or refine_callback is not None):
        ref = refine_population(
            cost, res.get("population_best", res.x[None, :]), rng, iterations=refine,
            callback=callback if refine_callback is None else refine_callback,
            iteration_offset=res.nit, sigma0=REFINE_SIGMA, stall_iterations=stall,
            stall_tol=stall_tol,
        )
        if ref.fun < res.fun:
            x = ref.x
        history = np.concatenate([history, np.minimum(ref.history, res.fun)])
        nfev += ref.nfev
        if ref.status == 1:
            status = PlanStatus.STOPPED
    return Run(x, history, nfev, status, res.message, opts)


def optimise_stack(stack, algorithm, opts, agents, iterations, rng, guesses, refine, callback,
                   stall=None, refine_callback=None, stall_tol=None, optimiser_stall=None,
                   refine_stall=None, refine_first=False) -> Run:
    """
    :func:`optimise` of a :class:`~mpa_planner.core.window_stack.WindowStack`'s windows at once.

    One population a window (``guesses`` ``(S, d)``, each seeded as :func:`optimise` seeds a
    grid route's), one optimiser run with ``independent`` populations, then one refinement of
    all windows' best agents. ``Run.x`` is ``(S, d)``: each window's best; the history and the
    callbacks' costs are the sum of the windows' costs. ``algorithm`` must take ``independent``
    (:attr:`~mpa_planner.core.optimizers.Optimizer.independent`). ``optimiser_stall``,
    ``refine_stall``: the optimiser's and the refinement's own stall iterations when ``stall``
    is given (None: ``stall``). ``refine_first``: every window is refined from its guess first,
    and the optimiser (then a second refinement) runs only on the windows whose cost that left
    infinite (a middle point inside an obstacle's margin: no local step mends it).
    """
    spec = OPTIMIZERS[algorithm]
    if not spec.independent:
        raise ValueError(f"algorithm={algorithm!r}: cannot optimise a stack of windows")
    stall_tol = GRID_STALL_TOL if stall_tol is None else stall_tol
    guesses = np.asarray(guesses, float)
    refine_cb = callback if refine_callback is None else refine_callback
    refine_opts = dict(sigma0=REFINE_SIGMA, stall_tol=stall_tol, independent=True,
                       stall_iterations=stall if stall is None or refine_stall is None
                       else refine_stall)
    if not (refine_first and refine):
        return _stack_run(stack, spec, opts, agents, iterations, rng, guesses, refine, callback,
                          refine_cb, refine_callback is not None, stall, stall_tol,
                          optimiser_stall, refine_opts)
    ref = refine_population(stack, guesses, rng, iterations=refine, callback=refine_cb,
                            **refine_opts)  # (each start's best: never dearer than its guess)
    x, f = np.array(ref.x), np.array(ref.fun)
    history, nfev = ref.history, ref.nfev
    status = PlanStatus.STOPPED if ref.status == 1 else PlanStatus.OK
    todo = np.flatnonzero(~np.isfinite(f))  # a middle point still inside: not a local fix
    message = "the windows refined from their seeds"
    if len(todo) and status == PlanStatus.OK:
        part = _StackPart(stack, todo)

        def over(cb, f_done):  # the part's callback as the whole stack's
            if cb is None:
                return None

            def whole(it, total, X):
                full = x.copy()
                full[todo] = X
                return cb(len(history) + it, f_done + total, full)
            return whole

        f_rest = float(np.sum(np.delete(f, todo)))
        r = _stack_run(part, spec, opts, agents, iterations, rng, x[todo], refine,
                       over(callback, f_rest), over(refine_cb, f_rest),
                       refine_callback is not None, stall, stall_tol, optimiser_stall,
                       refine_opts)
        ft = np.asarray(stack(r.x, todo), float)
        better = ft < f[todo]
        x[todo[better]], f[todo[better]] = r.x[better], ft[better]
        history = np.concatenate([history, f_rest + np.minimum(r.history, np.sum(f[todo]))])
        nfev += r.nfev + len(todo)
        status, message = r.status, r.message
        opts = r.options
    return Run(x, history, nfev, status, message, dict(opts, num_populations=1))


def _stack_run(stack, spec, opts, agents, iterations, rng, guesses, refine, callback, refine_cb,
               own_share, stall, stall_tol, optimiser_stall, refine_opts) -> Run:
    """
    Run the optimiser on every window of ``stack`` (one population each), then the refinement.

    ``own_share``: the refinement has a callback of its own (a time share) and runs even where
    the optimiser's stopped it.
    """
    opts = dict(opts)
    S = len(stack)
    init = np.empty((S, agents, stack.dim))
    for s in range(S):
        noise = rng.normal(0.0, GRID_SEED_NOISE, (agents - 1, stack.dim))
        init[s, 0] = guesses[s]
        init[s, 1:] = np.clip(guesses[s] + noise * (stack.upper - stack.lower),
                              stack.lower, stack.upper)
    run_opts = dict(opts, num_populations=S, independent=True, init=init.reshape(S * agents, -1))
    if spec.stalls and stall is not None:
        run_opts.update(stall_iterations=stall if optimiser_stall is None else optimiser_stall,
                        stall_tol=stall_tol)
    res = spec.minimize(stack, stack.lower, stack.upper, num_agents=agents,
                        max_iterations=iterations, seed=rng, callback=callback, **run_opts)
    x, f = np.array(res.x), np.array(res.fun)
    history, nfev = res.history, res.nfev
    status = PlanStatus.STOPPED if res.status == 1 else PlanStatus.OK
    if refine and (status == PlanStatus.OK or own_share):
        ref = refine_population(stack, x, rng, iterations=refine, callback=refine_cb,
                                iteration_offset=res.nit, **refine_opts)
        better = ref.fun < f
        x[better] = ref.x[better]
        history = np.concatenate([history, np.minimum(ref.history, np.sum(f))])
        nfev += ref.nfev
        if ref.status == 1:
            status = PlanStatus.STOPPED
    return Run(x, history, nfev, status, res.message, dict(opts, num_populations=1))


class _StackPart:
    """Windows ``rows`` of a stack as a stack of their own (rows of a call by ``rows[which]``)."""

    def __init__(self, stack, rows):
        self.stack, self.rows = stack, np.asarray(rows, int)
        self.dim, self.lower, self.upper = stack.dim, stack.lower, stack.upper

    def __len__(self) -> int:
        return len(self.rows)

    def __call__(self, X, which=None):
        return self.stack(X, self.rows if which is None else self.rows[np.asarray(which, int)])

    def gradient(self, X, which):
        return self.stack.gradient(X, self.rows[np.asarray(which, int)])


def _seeded_population(cost, algorithm, opts, agents, rng, guess, on_grid) -> np.ndarray:
    """Return the initial population: ``guess`` first, its neighbours, the rest spread out."""
    pops = opts.get("num_populations", 1) if OPTIMIZERS[algorithm].populations else 1
    init = initial_population(
        opts.get("init", "uniform"), pops * agents, cost.lower, cost.upper, rng
    )
    spread = GRID_SEED_NOISE if on_grid else SEED_NOISE
    noise = rng.normal(0.0, spread, (agents - 1, cost.dim)) * (cost.upper - cost.lower)
    init[0] = guess
    init[1:agents] = np.clip(guess + noise, cost.lower, cost.upper)
    return init
