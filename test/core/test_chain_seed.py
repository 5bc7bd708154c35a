"""
Narrow corridors: the seed on the route's chain of cells, and the plan it gives.

In corridors one cell wide, at a quarter cell of margin, the usual seed (the taut route's turns,
which touch the margin) makes the spline cut every corner; the chain of cell centres keeps it in
the cells, and pulled taut it cuts the corners only as far as the margin allows. Checked against
the map's own cells (brute force), not the planner's bounds.
"""

import numpy as np

from mpa_planner.core import Scene, map_from_grid, plan, seeding
from mpa_planner.core import synthetic_maps as synthetic
from mpa_planner.core.planner import _planning_slack
from mpa_planner.core.route import find_route
from mpa_planner.core.seeding import (CHAIN_SEED_ABOVE, chain_route_points, grid_route_points,
                                      seed_clearance, seed_shortfall, tighten_chain)
from block_maps import random_blocks  # test/core's helpers
from occupied_cells import cell_clearance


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


def _length(sc, x):
    pts = np.vstack([sc.start, np.reshape(x, (-1, 2)), sc.goal])
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def test_near_clearance_is_the_exact_distance_to_the_cells():
    rng = np.random.default_rng(3)
    occ = rng.random((30, 40)) < 0.3
    grid = map_from_grid(np.where(occ, 100, 0).astype(np.int8), 0.2, (-1.3, 2.1))
    # on the map and up to 8 cells off it (the search's window is clamped there)
    pts = rng.uniform((-2.9, 0.5), (-1.3 + 8.0 + 1.6, 2.1 + 6.0 + 1.6), (4000, 2))
    rows, cols = np.nonzero(occ)
    centres = grid.cell_centres(rows, cols)
    # brute force: every occupied cell's square (half side 0.1 m), the closed-form box distance
    gap = np.maximum(np.abs(pts[:, None, :] - centres[None, :, :]) - 0.1, 0.0)
    d = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)
    for reach in (1, 2):
        near = grid.near_clearance(pts, reach)
        close = d <= reach * 0.2
        assert np.allclose(near[close], d[close], rtol=0, atol=1e-12)
        assert np.all(near[~close] == reach * 0.2)  # capped at the reach
    assert np.any(d == 0.0) and np.all(grid.near_clearance(pts, 1)[d == 0.0] == 0.0)


def test_the_taut_chain_cuts_the_corners_and_keeps_the_margin():
    sc, grid, margin = _narrow_maze()
    m = margin + _planning_slack(sc, margin)
    res = grid.resolution
    chain = chain_route_points(find_route(sc, m))
    room = seeding.TIGHTEN_ROOM_CELLS[0] * res
    taut = tighten_chain(sc, chain, m, room)
    assert taut.shape == chain.shape
    assert _length(sc, taut) < 0.92 * _length(sc, chain)  # the corners cut
    # every point keeps margin + room, or what it and the points half-way to its neighbours had
    knots = np.vstack([sc.start, taut.reshape(-1, 2), sc.goal])
    b = np.vstack([sc.start, chain.reshape(-1, 2), sc.goal])
    for k in range(1, len(knots) - 1):
        had = min(cell_clearance(np.array([q, q]), grid)
                  for q in (b[k], 0.5 * (b[k] + b[k - 1]), 0.5 * (b[k] + b[k + 1])))
        assert cell_clearance(knots[[k, k]], grid) >= min(had, m + room) - 1e-9
    # its curve keeps the margin: the seed the plan takes
    assert seed_clearance(sc, taut, 0.25 * res) >= m


def _every_point_each_round(sc, x, margin, room, iterations):
    """tighten_chain's rounds as its docstring says them: every point tried every round."""
    grid = sc.grid
    reach = max(1, int(np.ceil((margin + room) / grid.resolution)))
    p = np.vstack([sc.start, np.reshape(x, (-1, 2)), sc.goal])
    need = margin + room

    def least(c, before, after):
        q = np.concatenate([c, 0.5 * (c + before), 0.5 * (c + after)])
        return grid.near_clearance(q, reach).reshape(3, -1).min(axis=0)

    cur = p[1:-1].copy()
    here = np.minimum(least(cur, p[:-2], p[2:]), need)
    for _ in range(iterations):
        mid = 0.5 * (p[:-2] + p[2:])
        for step in (0.5, 0.25):
            cand = cur + step * (mid - cur)
            c = least(cand, p[:-2], p[2:])
            ok = c >= here
            cur = np.where(ok[:, None], cand, cur)
            here = np.where(ok, np.minimum(c, need), here)
        p[1:-1] = cur
    return cur.ravel()


def test_the_taut_chain_is_every_point_tried_every_round():
    # tighten_chain tries only the points that moved or whose neighbours moved: the same chain
    sc, grid, margin = _narrow_maze()
    m = margin + _planning_slack(sc, margin)
    chain = chain_route_points(find_route(sc, m))
    for room, rounds in ((0.1, 20), (0.03, 7), (0.0, 60)):
        np.testing.assert_array_equal(
            tighten_chain(sc, chain, m, room * grid.resolution, rounds),
            _every_point_each_round(sc, chain, m, room * grid.resolution, rounds))


def test_a_maze_of_one_cell_corridors_is_planned_in_one_attempt_and_keeps_the_margin(monkeypatch):
    sc, grid, margin = _narrow_maze()
    r = plan(sc, margin=margin, seed=0)
    assert r.success, r.message
    assert r.settings["attempts"] == 1
    assert r.settings["seed_points"] == "taut chain"
    assert r.settings.get("windows", 0) > 1
    assert cell_clearance(np.asarray(r.path), grid) >= margin - 1e-9
    # shorter than the chain of cell centres, and than the plan from the chain not pulled taut
    route = find_route(sc, margin)
    assert r.length < 0.9 * route.length
    monkeypatch.setattr(seeding, "TIGHTEN_ITERATIONS", 0)
    slack = plan(sc, margin=margin, seed=0)
    assert slack.success and r.length < slack.length


def test_wide_corridors_keep_the_usual_seed():
    # the usual seed keeps to corridors three cells wide: the chain's is not taken (same plans)
    data, res = synthetic.maze(0, rows=6, cols=6, corridor=3)
    grid = map_from_grid(data, res)
    s, g = grid.cell_centres(np.array([1, data.shape[0] - 2]), np.array([1, data.shape[1] - 2]))
    r = plan(Scene(tuple(s), tuple(g), (), grid.bounds, grid=grid), margin=0.25 * res, seed=0)
    assert r.success and r.settings["seed_points"] == "turns"
    assert cell_clearance(np.asarray(r.path), grid) >= 0.25 * res - 1e-9


def test_the_grazing_points_of_all_legs_at_once_are_each_legs_own():
    """
    Every leg's grazing fractions found in one call are those the leg gives alone.

    On a route through random blocks (legs along their sides): each fraction lies more than the
    flank from the leg's ends, and its point's clearance bound is within PUSH_ROOM_CELLS cells of
    the margin.
    """
    sc = random_blocks(0)
    res, margin = sc.grid.resolution, 0.15
    corners = find_route(sc, margin).corners
    flank = seeding.FLANK_CELLS * res
    every = seeding._grazing(sc, corners, margin, res, flank)
    assert len(every) == len(corners) - 1
    alone = [seeding._grazing(sc, corners[k:k + 2], margin, res, flank)[0]
             for k in range(len(corners) - 1)]
    assert every == alone
    assert sum(map(len, every)) >= 3
    for k, fs in enumerate(every):
        a, b = corners[k], corners[k + 1]
        L = float(np.hypot(*(b - a)))
        for f in fs:
            assert flank < f * L < L - flank
            p = a + f * (b - a)
            bound = seeding.clearance_estimate(sc, p[None, :])[0]
            assert bound < margin + seeding.PUSH_ROOM_CELLS * res
