"""Occupancy grid -> circles: every occupied boundary cell covered, corridors kept open."""
import math

import numpy as np
import pytest

from mpa_planner.core import InvalidValueError, Scene, plan
from mpa_planner.core.occupancy import grid_to_circles


def _cells(grid):
    return [(r, c) for r, c in zip(*np.nonzero(grid))]


def test_every_boundary_cell_is_covered_and_circles_stay_near_cells():
    rng = np.random.default_rng(0)
    grid = (rng.random((40, 50)) < 0.3).astype(np.int16) * 100
    res, ox, oy = 0.1, -2.0, 1.0
    g = grid_to_circles(grid.ravel(), 50, 40, res, (ox, oy, 0.0))
    xy, r = g.circles[:, :2], g.circles[:, 2]
    assert np.all((np.isclose(r, res / math.sqrt(2))) | np.isclose(r, res * math.sqrt(2)))
    occ = grid >= 65
    for row, col in _cells(occ):
        corners = np.array([[ox + (col + a) * res, oy + (row + b) * res] for a in (0, 1) for b in (0, 1)])
        # some circle holds all four corners of the cell (boundary cells), or the cell is interior
        holds = np.all(np.hypot(corners[:, None, 0] - xy[None, :, 0], corners[:, None, 1] - xy[None, :, 1])
                       <= r[None, :] + 1e-12, axis=0)
        interior = all(0 <= row + dr < 40 and 0 <= col + dc < 50 and occ[row + dr, col + dc]
                       for dr in (-1, 0, 1) for dc in (-1, 0, 1))
        assert holds.any() or interior
    assert g.bounds == ((ox, ox + 5.0), (oy, oy + 4.0))


@pytest.mark.parametrize("width_cells", [1, 2, 3, 5])
def test_corridor_stays_open(width_cells):
    # two solid walls (rows) with a corridor of `width_cells` free rows between them
    res = 0.05
    h, w = 20 + width_cells, 60
    grid = np.zeros((h, w), dtype=np.int16)
    grid[:10] = 100
    grid[10 + width_cells:] = 100
    g = grid_to_circles(grid, w, h, res)
    y_mid = (10 + width_cells / 2.0) * res
    xs = np.linspace(0, w * res, 400)
    d = np.min(np.hypot(xs[:, None] - g.circles[None, :, 0], y_mid - g.circles[None, :, 1]) - g.circles[None, :, 2],
               axis=1)
    # each wall's circles reach at most half a cell into the corridor
    assert d.min() >= (width_cells / 2.0 - 0.5) * res - 1e-12
    if width_cells >= 2:
        assert d.min() > 0


def test_unknown_cells_and_threshold_and_rotation():
    grid = np.array([[-1, 0], [50, 100]], dtype=np.int16)
    assert len(grid_to_circles(grid, 2, 2, 1.0, unknown_is_occupied=True).circles) == 2     # -1 and 100
    assert len(grid_to_circles(grid, 2, 2, 1.0, unknown_is_occupied=False).circles) == 1
    assert len(grid_to_circles(grid, 2, 2, 1.0, occupied_threshold=50, unknown_is_occupied=False).circles) == 2
    one = np.array([[100]], dtype=np.int16)
    g = grid_to_circles(one, 1, 1, 2.0, (1.0, 1.0, math.pi / 2))
    assert g.circles[0] == pytest.approx([0.0, 2.0, math.sqrt(2.0)])                          # rotated by 90 deg


def test_bad_grids():
    with pytest.raises(InvalidValueError, match="resolution"):
        grid_to_circles([0], 1, 1, 0.0)
    with pytest.raises(InvalidValueError, match="expected width"):
        grid_to_circles([0, 0, 0], 2, 2, 1.0)
    with pytest.raises(InvalidValueError, match="width/height"):
        grid_to_circles([], 0, 5, 1.0)


def test_plan_through_a_corridor_in_a_map():
    res = 0.1
    grid = np.zeros((100, 100), dtype=np.int16)
    grid[48:52, :] = 100            # a wall across the map ...
    grid[48:52, 45:55] = 0          # ... with a 1 m gap
    g = grid_to_circles(grid, 100, 100, res)
    sc = Scene((2.0, 1.0), (8.0, 9.0), [tuple(c) for c in g.circles], g.bounds)
    res_ = plan(sc, seed=0, margin=0.1)
    assert res_.feasible
    cross = res_.path[np.argmin(np.abs(res_.path[:, 1] - 5.0))]
    assert 4.5 + 0.1 < cross[0] < 5.5 - 0.1
