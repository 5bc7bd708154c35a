"""
Narrow corridors: the seed on the route's chain of cells, and the plan it gives.

In corridors one cell wide, at a quarter cell of margin, the usual seed (the taut route's turns,
which touch the margin) makes the spline cut every corner; the chain of cell centres keeps it in
the cells. Checked against the map's own cells (brute force), not the planner's bounds.
"""

import numpy as np

from mpa_planner.core import Scene, map_from_grid, plan
from mpa_planner.core import synthetic_maps as synthetic
from mpa_planner.core.planner import _planning_slack
from mpa_planner.core.route import find_route
from mpa_planner.core.seeding import (CHAIN_SEED_ABOVE, chain_route_points, grid_route_points,
                                      seed_shortfall)
from occupied_cells import cell_clearance  # test/core's helper


def _narrow_maze():
    data, res = synthetic.maze(2, rows=9, cols=9, corridor=1)
    grid = map_from_grid(data, res)
    free = np.argwhere(~grid.occupied)
    a, b = free[np.argmin(free.sum(axis=1))], free[np.argmax(free.sum(axis=1))]
    s, g = grid.cell_centres(np.array([a[0], b[0]]), np.array([a[1], b[1]]))
    return Scene(tuple(s), tuple(g), (), grid.bounds, grid=grid), grid, 0.25 * res


def test_the_chain_seed_keeps_to_the_cells_where_the_usual_one_cuts_corners():
    sc, grid, margin = _narrow_maze()
    m = margin + _planning_slack(sc, margin)
    route = find_route(sc, m)
    assert route.found and len(route.corners) > 20  # a winding route
    res = grid.resolution
    chain = chain_route_points(route).reshape(-1, 2)
    knots = np.vstack([sc.start, chain, sc.goal])
    steps = np.hypot(*np.diff(knots, axis=0).T)
    assert steps.max() <= 2.0 * res + 1e-9 and steps.min() > 0.49 * res
    # every point keeps the margin from the cells (centres of the chain's cells, or on its steps)
    assert cell_clearance(np.repeat(chain, 2, axis=0), grid) >= m - 1e-9
    usual = grid_route_points(sc, route, m, max_points=20_000)
    assert seed_shortfall(sc, usual, m, 0.25 * res) > CHAIN_SEED_ABOVE
    assert seed_shortfall(sc, chain.ravel(), m, 0.25 * res) == 0.0


def test_a_maze_of_one_cell_corridors_is_planned_in_one_attempt_and_keeps_the_margin():
    sc, grid, margin = _narrow_maze()
    r = plan(sc, margin=margin, seed=0)
    assert r.success, r.message
    assert r.settings["attempts"] == 1
    assert r.settings["seed_points"] == "chain"
    assert r.settings.get("windows", 0) > 1
    assert cell_clearance(np.asarray(r.path), grid) >= margin - 1e-9
    # no longer than the chain of cell centres it started from
    route = find_route(sc, margin)
    assert r.length <= route.length * 1.05


def test_wide_corridors_keep_the_usual_seed():
    # the usual seed keeps to corridors three cells wide: the chain's is not taken (same plans)
    data, res = synthetic.maze(0, rows=6, cols=6, corridor=3)
    grid = map_from_grid(data, res)
    s, g = grid.cell_centres(np.array([1, data.shape[0] - 2]), np.array([1, data.shape[1] - 2]))
    r = plan(Scene(tuple(s), tuple(g), (), grid.bounds, grid=grid), margin=0.25 * res, seed=0)
    assert r.success and r.settings["seed_points"] == "turns"
    assert cell_clearance(np.asarray(r.path), grid) >= 0.25 * res - 1e-9
