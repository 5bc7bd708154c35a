"""
Paths down the middle of a corridor on a Nav2-like costmap (ROS-free: the node's session/worker).

The costmap is made here from Nav2's inflation formula and its OccupancyGrid translation (not
from the planner's code); paths are checked against its lethal cells' squares by brute force.
"""

import numpy as np
import pytest
from scipy import ndimage

from mpa_planner.app.costmap import Costmap
from mpa_planner.app.parameters import PARAMETERS, Settings
from mpa_planner.app.session import PlannerSession
from mpa_planner.app.status import Code
from mpa_planner.app.worker import PlannerWorker

RES = 0.05
WALL = 4  # cells of wall on each side
WIDTH = 1.2  # m between the walls
LENGTH = 8.0
MIDDLE = WALL * RES + WIDTH / 2
ROBOT_RADIUS = 0.22


def corridor_costmap():
    """Return the OccupancyGrid values of Nav2's costmap (inscribed 0.22, inflation 0.70, k 3)."""
    h, w = int(round(WIDTH / RES)) + 2 * WALL, int(round(LENGTH / RES))
    lethal = np.zeros((h, w), bool)
    lethal[:WALL], lethal[-WALL:], lethal[:, :WALL], lethal[:, -WALL:] = True, True, True, True
    d = ndimage.distance_transform_edt(~lethal) * RES  # centre to centre, as Nav2
    c = np.floor(252 * np.exp(-3.0 * (d - ROBOT_RADIUS))).clip(0, 252)
    c[d <= ROBOT_RADIUS] = 253
    c[d > 0.70] = 0
    c[lethal] = 254
    grid = np.where(c == 0, 0, 1 + (97 * (c - 1)) // 251)
    grid[c == 253], grid[c == 254] = 99, 100
    return grid.astype(np.int8), lethal


def lethal_distance(points, lethal):
    rows, cols = np.nonzero(lethal)
    x0, y0 = cols * RES, rows * RES
    best = np.inf
    for chunk in np.array_split(points, max(1, len(points) // 200)):
        dx = np.maximum(np.maximum(x0[None] - chunk[:, :1], chunk[:, :1] - (x0[None] + RES)), 0)
        dy = np.maximum(np.maximum(y0[None] - chunk[:, 1:], chunk[:, 1:] - (y0[None] + RES)), 0)
        best = min(best, float(np.hypot(dx, dy).min()))
    return best


def plan_on_corridor(start, goal, **params):
    values, lethal = corridor_costmap()
    v = {n: s.default for n, s in PARAMETERS.items()}
    v.update(robot_radius=ROBOT_RADIUS, seed=4, path_spacing=0.05, **params)
    s = Settings.from_values(v)
    ses = PlannerSession()
    ses.set_costmap(Costmap(values, RES, (0, 0), threshold=s.cost_threshold,
                            allow_unknown=s.allow_unknown))
    req = ses.request((*goal, None), s, start=(*start, None))
    w = PlannerWorker(lambda r: None)
    w.submit(req)
    assert req.done.wait(120)
    w.stop()
    assert req.code == Code.NONE, req.message
    path = req.result.path
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    step = 0.01
    dense = np.vstack([a + (b - a) * np.linspace(0, 1, max(2, int(np.hypot(*(b - a)) / step)))
                       [:, None] for a, b in zip(path[:-1], path[1:])])
    return path, dense, lethal, values


def test_a_path_along_the_corridor_keeps_to_its_middle():
    path, dense, lethal, _ = plan_on_corridor((1.0, MIDDLE + 0.1), (7.0, MIDDLE - 0.1))
    straight = (dense[:, 0] > 2.0) & (dense[:, 0] < 6.0)
    assert np.abs(dense[straight, 1] - MIDDLE).max() <= 0.05
    assert lethal_distance(dense, lethal) >= ROBOT_RADIUS - 1e-9


def test_a_robot_by_a_wall_drifts_to_the_middle_within_a_metre():
    values, _ = corridor_costmap()
    col = int(1.0 / RES)
    rows = np.arange(values.shape[0] // 2)
    row = int(rows[np.argmin(np.abs(values[rows, col].astype(int) - 90))])
    assert abs(int(values[row, col]) - 90) <= 2  # next to the lower wall
    start = ((col + 0.5) * RES, (row + 0.5) * RES)
    goal = (7.0, MIDDLE)
    path, dense, lethal, _ = plan_on_corridor(start, goal)
    # never closer to a lethal cell than the robot's disc allows (or than it started)
    here = lethal_distance(np.array([start]), lethal)
    assert lethal_distance(dense, lethal) >= min(ROBOT_RADIUS, here) - 1e-9
    past = (dense[:, 0] >= start[0] + 1.0) & (dense[:, 0] <= 6.5)
    assert past.any() and np.abs(dense[past, 1] - MIDDLE).max() <= 0.05
    # the cost does it: the shortest certified path stays by the wall longer
    _, shortest, _, _ = plan_on_corridor(start, goal, cost_weight=0.0)
    at = np.abs(shortest[:, 0] - (start[0] + 1.0)) < 0.01
    assert np.abs(shortest[at, 1] - MIDDLE).min() > 0.1


def test_the_shortest_path_mode_is_the_straight_line():
    # start and goal by the same wall: with no cost the certified path is the straight segment
    values, _ = corridor_costmap()
    y = (WALL + 6.5) * RES
    path, dense, lethal, _ = plan_on_corridor((1.0, y), (7.0, y), cost_weight=0.0)
    assert np.abs(dense[:, 1] - y).max() <= 1e-6
    assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(6.0, abs=1e-6)
