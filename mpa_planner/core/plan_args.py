"""
The arguments of :func:`~mpa_planner.core.plan`, resolved against the preset and validated once.

:func:`resolve` turns what the caller gave (None: the preset's) into a frozen :class:`PlanArgs`;
every bad value is an :class:`~mpa_planner.core.scene.InvalidValueError` naming its field.
:func:`with_costs` resolves the cost term (its weight, and the costs it integrates).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .costfield import NAV2_INFLATION, CostField
from .objective import OBJECTIVES
from .optimizers import OPTIMIZERS
from .optimizers.common import make_rng
from .presets import DEFAULT_COST_WEIGHT, PRESETS
from .scene import InvalidValueError
from .seeding import FLANK_CELLS

__all__ = ["PlanArgs", "resolve", "with_costs", "seeded", "check_int", "check_real",
           "check_positive"]

ALGORITHMS = tuple(OPTIMIZERS)


@dataclass(frozen=True)
class PlanArgs:
    """
    One plan's settings, resolved and validated (see :func:`~mpa_planner.core.plan`).

    ``num_middle_points`` / ``num_interpolation_points`` None: chosen from the route.
    ``options``: the optimiser's options (the preset's, then the caller's ``given_options``).
    ``automatic_budget``: agents and iterations are the planner's own (its attempts on a map),
    so runs on a grid route may end once they stall.
    """

    preset: str
    algorithm: str
    objective: str
    margin: float
    num_agents: int
    max_iterations: int
    num_middle_points: int | None
    num_interpolation_points: int | None
    penalty: float
    refine: int
    route_seed: bool
    path_spacing: float | None
    flank_cells: float
    cost_weight: float
    options: dict
    given_options: frozenset
    refine_given: bool
    budget_given: bool
    flank_given: bool
    automatic_budget: bool = False

    @property
    def safeguards(self) -> bool:
        """Planning slack and the best-certified-agent fallback (not for the paper's objective)."""
        return PRESETS[self.preset]["safeguards"] and self.objective == "certified"

    def but(self, **changes) -> "PlanArgs":
        """Return a copy with ``changes`` (an attempt's budget and flank)."""
        return dataclasses.replace(self, **changes)


def resolve(*, preset="default", algorithm=None, objective="certified", margin=0.0,
            num_agents=None, max_iterations=None, num_middle_points=None,
            num_interpolation_points=None, penalty=None, refine=None, route_seed=None,
            path_spacing=None, flank_cells=None, cost_weight=0.0, options=None) -> PlanArgs:
    """Return the :class:`PlanArgs` of :func:`plan`'s arguments (``cost_weight`` resolved)."""
    if preset not in PRESETS:
        raise InvalidValueError("preset", preset, f"must be one of {tuple(PRESETS)}")
    p = PRESETS[preset]
    algorithm = p["algorithm"] if algorithm is None else algorithm
    if algorithm not in ALGORITHMS:
        raise InvalidValueError("algorithm", algorithm, f"must be one of {ALGORITHMS}")
    if objective not in OBJECTIVES:
        raise InvalidValueError("objective", objective, f"must be one of {OBJECTIVES}")
    n_mid = p["num_middle_points"] if num_middle_points is None else num_middle_points
    n_int = (p["num_interpolation_points"] if num_interpolation_points is None
             else num_interpolation_points)
    return PlanArgs(
        preset=preset, algorithm=algorithm, objective=objective, margin=margin,
        num_agents=check_int("num_agents", _or(num_agents, p["num_agents"]), 2),
        max_iterations=check_int("max_iterations", _or(max_iterations, p["max_iterations"]), 1),
        num_middle_points=None if n_mid is None else check_int("num_middle_points", n_mid, 1),
        num_interpolation_points=(None if n_int is None
                                  else check_int("num_interpolation_points", n_int, 2)),
        penalty=check_real("penalty", _or(penalty, p["penalty"])),
        refine=check_int("refine", _or(refine, p["refine"]), 0),
        route_seed=_check_bool("route_seed", _or(route_seed, p["route_seed"])),
        path_spacing=(None if path_spacing is None
                      else check_positive("path_spacing", path_spacing, "m")),
        flank_cells=check_positive("flank_cells", _or(flank_cells, FLANK_CELLS), "cells"),
        cost_weight=float(cost_weight),
        options=_optimiser_options(p, algorithm, dict(options or {})),
        given_options=frozenset(options or ()),
        refine_given=refine is not None,
        budget_given=num_agents is not None or max_iterations is not None,
        flank_given=flank_cells is not None,
    )


def _or(value, default):
    return default if value is None else value


def _optimiser_options(p: dict, algorithm: str, options: dict) -> dict:
    """Return the preset's options that ``algorithm`` takes, updated by the caller's."""
    spec = OPTIMIZERS[algorithm]
    allowed = spec.options
    unknown = set(options) - allowed
    if unknown:
        raise InvalidValueError(
            "options", sorted(unknown), f"not options of {algorithm}: {sorted(allowed)}"
        )
    for name, value in options.items():
        why = spec.bad_option(name, value)
        if why:
            raise InvalidValueError(name, value if np.ndim(value) == 0 else np.shape(value), why)
    opts = {k: v for k, v in p["options"].items() if k in allowed}
    if algorithm != p["algorithm"]:
        opts = {k: v for k, v in opts.items() if k == "init"}
    opts.update(options)
    return opts


def with_costs(scene, preset, objective, margin, cost_weight, inflation_radius,
               cost_scaling_factor):
    """Return ``(scene, weight)``: the weight asked for (or the default) and the costs it uses."""
    if cost_weight is None:
        cost_weight = (DEFAULT_COST_WEIGHT if scene.costs is not None and preset != "paper"
                       and objective == "certified" else 0.0)
    cost_weight = check_real("cost_weight", cost_weight)
    if not np.isfinite(cost_weight) or cost_weight < 0:
        raise InvalidValueError("cost_weight", cost_weight, "must be finite and >= 0")
    if cost_weight > 0 and scene.costs is None:
        r, k = NAV2_INFLATION
        costs = CostField.from_distance(
            scene, float(margin), r if inflation_radius is None else float(inflation_radius),
            k if cost_scaling_factor is None else float(cost_scaling_factor))
        scene = scene.with_costs(costs)
    return scene, cost_weight


def seeded(seed):
    """Return :func:`make_rng` of ``seed``; a bad one is an InvalidValueError naming ``seed``."""
    try:
        return make_rng(seed)
    except ValueError:
        raise InvalidValueError(
            "seed", seed, "must be a non-negative integer, a numpy Generator or None") from None


def check_int(name, value, low):
    """Return ``value`` as an int if it is an integer >= ``low``, else InvalidValueError."""
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or value < low
    ):
        raise InvalidValueError(name, value, f"must be an integer >= {low}")
    return int(value)


def check_real(name, value):
    """Return ``value`` as a float if it is a real number (bounds are the user's to check)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)):
        raise InvalidValueError(name, value, "must be a number")
    return float(value)


def _check_bool(name, value):
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidValueError(name, value, "must be True or False (or None)")
    return bool(value)


def check_positive(name, value, unit):
    """Return ``value`` as a float if it is a finite number > 0, else InvalidValueError."""
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
        or value <= 0
    ):
        raise InvalidValueError(name, value, f"must be a finite number > 0 {unit}")
    return float(value)
