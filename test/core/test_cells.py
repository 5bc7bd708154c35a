"""
A map's squares found by its cells: the same pairs as the k-d tree's, the same certificate.

The certificate's first pass and the published path's check look up the exposed squares near
each point by the cells around it (``OccupancyMap.squares_near``) instead of a ball query of the
squares' k-d tree; checked against the tree itself and against the tree's certificate.
"""

import numpy as np
import pytest

from mpa_planner.core import Scene, map_from_grid, plan, synthetic_maps
from mpa_planner.core.geometry import polyline_clearance, spline_clearance
from mpa_planner.core.grid import OccupancyMap
from mpa_planner.core.windows import whole_spline


def test_squares_near_are_the_k_d_trees_ball_query():
    rng = np.random.default_rng(5)
    occ = rng.random((40, 50)) < 0.35
    grid = map_from_grid(np.where(occ, 100, 0).astype(np.int8), 0.1, (2.0, -1.0))
    pts = rng.uniform((1.9, -1.1), (2.0 + 5.1, -1.0 + 4.1), (2000, 2))
    radius = rng.uniform(0.0, 0.35, len(pts))
    ii, kk = grid.squares_near(pts, radius)
    lists = grid.square_tree().query_ball_point(pts, radius)
    want = {(i, k) for i, members in enumerate(lists) for k in members}
    assert set(zip(ii.tolist(), kk.tolist())) == want and len(ii) == len(want)
    assert grid.squares_near(pts, 10.0) is None  # too far for the cells: the tree's


def test_the_certificate_by_the_cells_is_the_certificate_by_the_tree(monkeypatch):
    # a planned curve, which keeps clear of the walls, and that curve shaken: grazing, crossing
    data, res = synthetic_maps.maze(1, rows=8, cols=8, corridor=2)
    grid = map_from_grid(data, res)
    s, g = grid.cell_centres(np.array([1, data.shape[0] - 2]), np.array([1, data.shape[1] - 2]))
    r = plan(Scene(tuple(s), tuple(g), (), grid.bounds, grid=grid), margin=0.25 * res, seed=0)
    assert r.success
    knots = np.vstack([s, r.middle_points, g])
    rng = np.random.default_rng(2)
    got = []
    for shake in (0.0, 0.0, 0.1, 0.2, 0.4, 0.8):
        pts = knots.copy()
        pts[1:-1] += rng.normal(0, shake * res, pts[1:-1].shape)
        spline = whole_spline(r.knots_t, pts[:, 0] + 1j * pts[:, 1])
        both = []
        for by_cells in (True, False):
            if not by_cells:
                monkeypatch.setattr(OccupancyMap, "squares_near", lambda *a: None)
            sq = grid.exposed_squares()
            c = spline_clearance(np.asarray(spline.c), r.knots_t, np.zeros((0, 3)), squares=sq,
                                 grid=grid)
            p = polyline_clearance(spline(np.linspace(0, 1, 2000)), np.zeros((0, 3)),
                                   squares=sq, grid=grid)[0]
            both.append((c.lower, c.upper, p))
            monkeypatch.undo()
        assert both[0] == pytest.approx(both[1], abs=1e-12)
        got.append(both[0][0])
    assert got[0] >= 0.25 * res - 1e-9 and min(got) < 0  # clear of the walls, and through them
