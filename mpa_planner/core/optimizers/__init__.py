"""Population-vectorised optimisers with a ``scipy.optimize``-style interface."""

from .mpa import minimize_mpa, levy_steps
from .pso import minimize_pso

__all__ = ["minimize_mpa", "minimize_pso", "levy_steps"]
