"""
Population-vectorised optimisers with a ``scipy.optimize``-style interface, and their registry.

:data:`OPTIMIZERS` names each with what the planner needs to know of it: the function, the
options it takes, and whether it runs sub-populations (``num_populations``) and stops once
stalled (``stall_iterations`` / ``stall_tol``). The planner asks the registry, never the name.
"""

from dataclasses import dataclass
from typing import Callable

from .mpa import levy_steps, minimize_mpa
from .pso import minimize_pso

__all__ = ["minimize_mpa", "minimize_pso", "levy_steps", "Optimizer", "OPTIMIZERS"]


@dataclass(frozen=True)
class Optimizer:
    """One optimiser: ``minimize(fun, lower, upper, num_agents=, max_iterations=, ...)``."""

    minimize: Callable
    options: frozenset
    populations: bool
    stalls: bool


OPTIMIZERS = {
    "mpa": Optimizer(minimize_mpa, frozenset(
        {"fads", "p", "levy_beta", "levy_scale", "variant", "num_populations", "init"}),
        populations=True, stalls=True),
    "pso": Optimizer(minimize_pso, frozenset(
        {"inertia", "inertia_damping", "c1", "c2", "alpha", "init"}),
        populations=False, stalls=False),
}
