"""
Named settings of :func:`~mpa_planner.core.plan`: the paper's configuration and the default.

``"paper"`` is exactly the paper's MPA configuration (simulation 1: 25 agents x 500 iterations,
N = 4, M = 100, rho = 100) with nothing added (no planning slack, no best-certified-agent
fallback: ``safeguards``); ``"default"`` is what :func:`plan` uses unless told otherwise
(``None``: N from the route's turns, M from N).
"""

from __future__ import annotations

__all__ = ["PRESETS", "DEFAULT_COST_WEIGHT"]

PRESETS: dict[str, dict] = {
    "paper": dict(
        algorithm="mpa",
        num_agents=25,
        max_iterations=500,
        num_middle_points=4,
        num_interpolation_points=100,
        penalty=100.0,
        options=dict(variant="original", num_populations=1, init="uniform"),
        refine=0,
        route_seed=False,
        safeguards=False,
    ),
    "default": dict(
        algorithm="mpa",
        num_agents=20,
        max_iterations=150,
        num_middle_points=None,
        num_interpolation_points=None,
        penalty=100.0,
        options=dict(variant="original", num_populations=2, init="lhs"),
        refine=100,
        route_seed=True,
        safeguards=True,
    ),
}

#: the cost term's weight when the scene has costs (a Nav2 costmap's) and none is given: a metre
#: along an inscribed edge costs this many metres more (see costfield.py; measured in README,
#: *Beside Nav2's planners*)
DEFAULT_COST_WEIGHT = 2.0
