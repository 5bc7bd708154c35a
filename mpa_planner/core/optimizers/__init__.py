"""
Population-vectorised optimisers with a ``scipy.optimize``-style interface, and their registry.

:data:`OPTIMIZERS` names each with what the planner needs to know of it: the function, the
options it takes, and whether it runs sub-populations (``num_populations``) and stops once
stalled (``stall_iterations`` / ``stall_tol``). The planner asks the registry, never the name.
"""

import numbers
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .mpa import levy_steps, minimize_mpa
from .pso import minimize_pso

__all__ = ["minimize_mpa", "minimize_pso", "levy_steps", "Optimizer", "OPTIMIZERS"]


def _real(low=None, high=None, low_open=False, high_open=False):
    """Return a check of a real option within ``low``..``high`` (None: unbounded)."""
    def check(v):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) \
                or not np.isfinite(v):
            return "must be a finite number"
        if low is not None and (v < low or (low_open and v == low)):
            return f"must be {'>' if low_open else '>='} {low}"
        if high is not None and (v > high or (high_open and v == high)):
            return f"must be {'<' if high_open else '<='} {high}"
        return None
    return check


def _integer(low):
    def check(v):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral) or v < low:
            return f"must be an integer >= {low}"
        return None
    return check


def _one_of(*names):
    def check(v):
        return None if isinstance(v, str) and v in names else f"must be one of {names}"
    return check


def _init(v):
    if isinstance(v, str):
        return None if v in ("uniform", "lhs") else "must be 'uniform', 'lhs' or an array"
    a = np.asarray(v)
    if a.ndim != 2 or a.dtype.kind not in "iuf" or not np.all(np.isfinite(a)):
        return "must be 'uniform', 'lhs' or a finite (agents, dimensions) array"
    return None


@dataclass(frozen=True)
class Optimizer:
    """
    One optimiser: ``minimize(fun, lower, upper, num_agents=, max_iterations=, ...)``.

    ``checks``: each option's check (a reason when a value is bad, else None).
    """

    minimize: Callable
    checks: dict
    populations: bool
    stalls: bool
    #: takes ``independent=True``: its populations are separate problems (a stack of windows)
    independent: bool = False

    @property
    def options(self) -> frozenset:
        """Return the names of the options it takes."""
        return frozenset(self.checks)

    def bad_option(self, name: str, value):
        """Return why ``value`` is no value of option ``name``, or None when it is one."""
        return self.checks[name](value)


OPTIMIZERS = {
    "mpa": Optimizer(minimize_mpa, {
        "fads": _real(0.0, 1.0), "p": _real(0.0, low_open=True),
        "levy_beta": _real(0.0, 2.0, low_open=True, high_open=True),
        "levy_scale": _real(0.0, low_open=True), "variant": _one_of("original", "simplified"),
        "num_populations": _integer(1), "init": _init,
    }, populations=True, stalls=True, independent=True),
    "pso": Optimizer(minimize_pso, {
        "inertia": _real(), "inertia_damping": _real(0.0, 1.0, low_open=True),
        "c1": _real(0.0), "c2": _real(0.0), "alpha": _real(0.0, low_open=True), "init": _init,
    }, populations=False, stalls=False),
}
