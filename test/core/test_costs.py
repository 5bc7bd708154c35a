"""The traversal cost term: its field, its integral, its defaults; it never buys unsafety."""

import numpy as np
import pytest

from mpa_planner.core import PathCost, Scene, plan, planner, scenes
from mpa_planner.core.costfield import CostField, nav2_costmap_cost
from mpa_planner.core.grid import OccupancyMap
from mpa_planner.core.scene import InvalidValueError


def test_nav2_published_values_map_back_to_their_costs():
    c = np.arange(1, 253)
    published = 1 + (97 * (c - 1)) // 251  # Costmap2DPublisher's translation
    back = nav2_costmap_cost(published) * 252
    assert np.abs(back - c).max() <= 251 / 97 / 2 + 1e-9  # within half a band
    assert nav2_costmap_cost(np.array([0, 99, 100, -1])).tolist() == [0.0, 1.0, 1.0, 0.0]


def test_the_distance_field_costs_follow_nav2s_inflation_formula():
    sc = Scene((0.0, 0.0), (1.0, 1.0), [(5.0, 5.0, 1.0)], ((0.0, 10.0), (0.0, 10.0)))
    f = CostField.from_distance(sc, 0.2, 1.5, 3.0)
    res = f.resolution
    h, w = f.values.shape
    rows, cols = np.indices((h, w))
    x, y = (cols + 0.5) * res, (rows + 0.5) * res
    d = np.hypot(x - 5.0, y - 5.0) - 1.0
    want = np.where(d <= 0.2, 1.0, np.exp(-3.0 * (d - 0.2)))
    want[d > 1.5] = 0.0
    assert np.allclose(f.values, want, atol=1e-12)
    # the integrand is the square of the cost (COST_POWER), bilinear: the squares at the centres
    assert np.allclose(f.at(x, y), want ** 2, atol=1e-12)
    linear = CostField(f.values, res, f.origin, power=1)
    assert np.allclose(linear.at(x, y), want, atol=1e-12)
    with pytest.raises(InvalidValueError, match="power"):
        CostField(f.values, res, f.origin, power=0)


def test_the_cost_term_is_the_integral_of_the_cost_along_the_samples():
    grid = OccupancyMap(np.zeros((40, 40), bool), 0.25)
    sc = Scene((1.0, 5.0), (9.0, 5.0), (), grid.bounds, grid=grid)
    f = CostField(np.full((40, 40), 0.5), 0.25)
    cost = PathCost(sc.with_costs(f), 1, 50, costs=f, cost_weight=3.0)
    t = cost.terms(np.array([[5.0, 5.0]]))  # the straight segment, 8 m
    assert t.length[0] == pytest.approx(8.0)
    assert t.cost[0] == pytest.approx(8.0 + 3.0 * 0.5 ** 2 * 8.0)  # w * integral of f^2 ds
    assert cost.traversal_of([5.0, 5.0]) == pytest.approx(0.5 ** 2 * 8.0)
    with pytest.raises(InvalidValueError, match="cost_weight"):
        PathCost(sc, 1, 50, costs=f, cost_weight=-1.0)
    with pytest.raises(InvalidValueError, match="costs"):
        CostField(np.full((2, 2), 1.5), 0.1)


def test_the_weight_defaults_on_with_costs_and_off_without_and_for_the_paper():
    occupied = np.zeros((60, 60), bool)
    occupied[20:40, 28:32] = True
    grid = OccupancyMap(occupied, 0.1)
    sc = Scene((1.0, 3.0), (5.0, 3.0), (), grid.bounds, grid=grid)
    plain = plan(sc, seed=1, margin=0.2)
    assert plain.success and plain.settings["cost_weight"] == 0.0
    costs = CostField.from_distance(sc, 0.2)
    costed = plan(sc.with_costs(costs), seed=1, margin=0.2)
    assert costed.success and costed.settings["cost_weight"] == planner.DEFAULT_COST_WEIGHT
    asked = plan(sc, seed=1, margin=0.2, cost_weight=planner.DEFAULT_COST_WEIGHT)
    assert asked.success and asked.traversal_cost > 0  # built from the distance field
    # the cost pulls the path away from the block: cheaper and longer than the shortest
    assert costs.integral(asked.path) < costs.integral(plain.path)
    assert asked.length > plain.length
    paper = plan(scenes.get("1a").with_costs(CostField(np.zeros((4, 4)), 1.0, (-1, -1))),
                 preset="paper", seed=0, max_iterations=5)
    assert paper.settings["cost_weight"] == 0.0


def test_a_cost_aware_plan_that_is_not_certified_is_planned_again_without_the_cost(monkeypatch):
    occupied = np.zeros((60, 60), bool)
    occupied[20:40, 28:32] = True
    grid = OccupancyMap(occupied, 0.1)
    sc = Scene((1.0, 3.0), (5.0, 3.0), (), grid.bounds, grid=grid)
    real, weights = planner._plan_once, []

    def uncertified_with_cost(scene, args, *rest):
        weights.append(args.cost_weight)
        out = real(scene, args, *rest)
        if args.cost_weight > 0:
            out.feasible = False
        return out

    monkeypatch.setattr(planner, "_plan_once", uncertified_with_cost)
    res = plan(sc, seed=2, margin=0.2, cost_weight=1.0)
    assert res.success and res.settings["cost_weight"] == 0.0
    assert "not certified" in res.message
    assert weights[0] == 1.0 and weights[-1] == 0.0
