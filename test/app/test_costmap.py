"""
Nav2's costmap as obstacles (ROS-free): threshold, unknown cells, a way out of the margin.

Checked against the costmap's own cells (squares), independently of the planner's model: a
dense sampling of the returned polyline, its distance to each cell square by brute force.
"""

import numpy as np
import pytest

from mpa_planner.core import plan
from mpa_planner.core.scene import OccupiedError
from mpa_planner.app.costmap import Costmap
from mpa_planner.app.parameters import PARAMETERS, Settings
from mpa_planner.app.session import PlannerSession
from mpa_planner.app.status import Code, InputError
from mpa_planner.app.worker import PlannerWorker

RES = 0.05


def settings(**kw):
    return Settings.from_values({**{n: s.default for n, s in PARAMETERS.items()}, **kw})


def room_costmap():
    """
    60 x 60 cells (3 m): a lethal wall along column 30 with a door (rows 25-34), inflated.

    Nav2-like costs: 99 (inscribed) up to 3 cells from a lethal cell, then 60 ... 1 decaying out to
    8 cells; unknown (-1) in the top-right corner.
    """
    h = w = 60
    lethal = np.zeros((h, w), bool)
    lethal[:, 30] = True
    lethal[25:35, 30] = False
    from scipy import ndimage

    d = ndimage.distance_transform_edt(~lethal)  # cells to the nearest lethal cell
    cost = np.where(d <= 3, 99, np.clip(np.round(60 * (8 - d) / 5), 0, 60)).astype(np.int8)
    cost[lethal] = 100
    cost[50:, 50:] = -1
    return cost


def _dense(path, step=0.002):
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + (b - a) * np.linspace(0, 1, n + 1)[1:, None])
    return np.vstack([np.atleast_2d(p) for p in out])


def distance_to_cells(points, mask, res=RES, origin=(0.0, 0.0)):
    """Least distance (m) from ``points`` (P, 2) to the squares of the cells in ``mask``."""
    rows, cols = np.nonzero(mask)
    x0 = origin[0] + cols * res
    y0 = origin[1] + rows * res
    best = np.inf
    for chunk in np.array_split(points, max(1, len(points) // 500)):
        dx = np.maximum(np.maximum(x0[None] - chunk[:, :1], chunk[:, :1] - (x0[None] + res)), 0)
        dy = np.maximum(np.maximum(y0[None] - chunk[:, 1:], chunk[:, 1:] - (y0[None] + res)), 0)
        best = min(best, float(np.hypot(dx, dy).min()))
    return best


def test_cells_at_the_threshold_are_obstacles_and_unknown_ones_as_configured():
    cost = room_costmap()
    free_unknown = Costmap(cost, RES, (0, 0), threshold=99, allow_unknown=True)
    assert np.array_equal(free_unknown.grid.occupied, cost >= 99)
    assert np.array_equal(free_unknown.lethal, cost == 100)
    blocked_unknown = Costmap(cost, RES, (0, 0), threshold=50, allow_unknown=False)
    assert np.array_equal(blocked_unknown.grid.occupied, (cost >= 50) | (cost < 0))
    assert np.array_equal(blocked_unknown.lethal, (cost == 100) | (cost < 0))
    assert free_unknown.same_obstacles(Costmap(cost.copy(), RES, (0, 0), threshold=99,
                                               allow_unknown=True))
    assert not free_unknown.same_obstacles(blocked_unknown)


def _plan_request(req):
    done = []
    w = PlannerWorker(done.append)
    w.submit(req)
    assert req.done.wait(120)
    w.stop()
    return req


def _distances_along(pts, mask):
    """Least distance (m) of each point of ``pts`` (P, 2) to the squares of ``mask``."""
    return np.array([distance_to_cells(p[None, :], mask) for p in pts])


@pytest.mark.parametrize("margin", [0.1, 0.2])
def test_a_start_by_a_wall_gets_a_straight_way_out_and_then_the_robot_disc_keeps_the_margin(
        margin):
    cost = room_costmap()
    cm = Costmap(cost, RES, (0, 0), threshold=100, allow_unknown=True)
    s, ses = settings(robot_radius=margin, path_spacing=0.05), PlannerSession()
    ses.set_costmap(cm)
    start = (28.5 * RES, 10.5 * RES, None)  # 1.5 cells from the wall: cost 99 (inscribed)
    goal = (45.5 * RES, 45.5 * RES, None)  # through the door
    assert cost[10, 28] == 99
    here = distance_to_cells(np.array([start[:2]]), cost == 100)
    assert here == pytest.approx(1.5 * RES) and here < margin
    req = _plan_request(ses.request(goal, s, start=start))
    assert req.code == Code.NONE, req.message
    assert req.lead_in == start[:2] and req.lead_out is None
    path = req.result.path
    assert np.allclose(path[0], start[:2]) and np.allclose(path[-1], goal[:2])
    pts = _dense(path, step=0.005)
    d = _distances_along(pts[::4], cost == 100)
    # independent of the planner: never closer to a lethal cell than the robot was ...
    assert d.min() >= here - 1e-9
    # ... and once the disc is clear, it stays clear of every lethal cell's square
    first = int(np.argmax(d >= margin - 1e-9))
    assert d[first:].min() >= margin - 1e-9
    assert np.hypot(*(pts[::4][first] - start[:2])) <= margin - here + 5 * RES
    spacing = np.hypot(*np.diff(path, axis=0).T)
    assert spacing.max() <= 0.05 + 1e-9
    # the path is valid for IsPathValid from the robot, and not from elsewhere
    assert ses.check_path(path, margin, robot=start[:2]).valid
    assert not ses.check_path(path, margin).valid
    # its own way out does not make the published path look blocked (no replan loop)
    assert ses.finished(req)
    assert ses.replan_request(s) is None


def test_a_goal_by_a_wall_is_reached_by_a_straight_segment_at_the_end():
    cost = room_costmap()
    cm = Costmap(cost, RES, (0, 0), threshold=100, allow_unknown=True)
    s, ses = settings(robot_radius=0.15, path_spacing=0.05), PlannerSession()
    ses.set_costmap(cm)
    start, goal = (10.5 * RES, 40.5 * RES, None), (28.5 * RES, 12.5 * RES, None)
    req = _plan_request(ses.request(goal, s, start=start))
    assert req.code == Code.NONE, req.message
    assert req.lead_in is None and req.lead_out == goal[:2]
    path = req.result.path
    assert np.allclose(path[-1], goal[:2])
    d = _distances_along(_dense(path, step=0.02), cost == 100)
    assert d.min() >= distance_to_cells(np.array([goal[:2]]), cost == 100) - 1e-9
    assert ses.finished(req)
    assert ses.last_goal[:2] == goal[:2]


def test_a_start_or_goal_in_a_lethal_cell_is_occupied():
    cost = room_costmap()
    cm = Costmap(cost, RES, (0, 0), threshold=100, allow_unknown=True)
    with pytest.raises(OccupiedError) as e:
        cm.escape_point("start", (30.5 * RES, 5.5 * RES), 0.0)
    assert e.value.field == "start" and "lethal" in str(e.value)
    s, ses = settings(), PlannerSession()
    ses.set_costmap(cm)
    for start, goal, code in (
        ((30.5 * RES, 5.5 * RES, None), (45 * RES, 45 * RES, None), Code.START_OCCUPIED),
        ((10 * RES, 10 * RES, None), (30.5 * RES, 50.5 * RES, None), Code.GOAL_OCCUPIED),
    ):
        with pytest.raises(InputError) as e:
            ses.request(goal, s, start=start)
        assert e.value.code == code


def test_a_start_that_keeps_the_margin_plans_from_itself():
    cm = Costmap(room_costmap(), RES, (0, 0), threshold=100, allow_unknown=True)
    assert cm.escape_point("start", (10.5 * RES, 10.5 * RES), 0.22) is None
    q = cm.escape_point("start", (28.5 * RES, 10.5 * RES), 0.22)
    assert q is not None and q[0] < 28.5 * RES  # away from the wall
    assert cm.clearance_of(*q) >= 0.22


def test_unknown_cells_block_when_not_allowed():
    cost = np.zeros((40, 40), np.int8)
    cost[:, 20] = -1  # an unknown band splits the map
    s = settings()
    for allow, reachable in ((True, True), (False, False)):
        ses = PlannerSession()
        ses.set_costmap(Costmap(cost, RES, (0, 0), threshold=100, allow_unknown=allow))
        req = ses.request((35 * RES, 20 * RES, None), s, start=(5 * RES, 20 * RES, None))
        res = plan(req.scene, seed=1, **{k: v for k, v in req.plan_kwargs.items() if k != "seed"})
        assert res.success is reachable
        if not reachable:
            assert res.status == "unreachable"


def test_via_poses_make_one_path_through_each_in_order():
    cm = Costmap(room_costmap(), RES, (0, 0), threshold=100, allow_unknown=True)
    s, ses = settings(seed=5, robot_radius=0.1), PlannerSession()
    ses.set_costmap(cm)
    vias = [(10 * RES, 50 * RES, None), (45 * RES, 30 * RES, None)]
    req = ses.request((45 * RES, 5 * RES, 0.5), s, start=(5 * RES, 5 * RES, None), vias=vias)
    assert len(req.legs) == 2
    done = []
    w = PlannerWorker(done.append)
    w.submit(req)
    assert req.done.wait(60)
    w.stop()
    assert req.code == Code.NONE, req.message
    path = req.result.path
    for v in vias:  # each via point is a pose of the path
        assert np.min(np.hypot(path[:, 0] - v[0], path[:, 1] - v[1])) < 1e-9
    assert np.allclose(path[0], (5 * RES, 5 * RES)) and np.allclose(path[-1], (45 * RES, 5 * RES))
    assert distance_to_cells(_dense(path), room_costmap() == 100) >= s.margin - 1e-9
    # the order: the first via point comes before the second
    i0 = int(np.argmin(np.hypot(*(path - vias[0][:2]).T)))
    i1 = int(np.argmin(np.hypot(*(path - vias[1][:2]).T)))
    assert 0 < i0 < i1 < len(path) - 1
    assert req.result.length == pytest.approx(np.hypot(*np.diff(path, axis=0).T).sum(), rel=0.01)


def test_a_via_pose_in_a_lethal_cell_names_it():
    cm = Costmap(room_costmap(), RES, (0, 0), threshold=100, allow_unknown=True)
    s, ses = settings(), PlannerSession()
    ses.set_costmap(cm)
    with pytest.raises(InputError) as e:
        ses.request((45 * RES, 5 * RES, None), s, start=(5 * RES, 5 * RES, None),
                    vias=[(30.5 * RES, 10.5 * RES, None)])
    assert e.value.code == Code.GOAL_OCCUPIED and "goals[0]" in str(e.value)


def test_a_partial_update_is_the_costmap_of_the_patched_values():
    # Nav2's costmap_updates: a patch of cells; the result is the costmap of the whole new values,
    # its lattice updated locally (no whole build)
    v = np.zeros((300, 400), dtype=np.int8)
    v[100:200, 150] = 100
    base = Costmap(v, 0.05, (1.0, 2.0), threshold=100, allow_unknown=True)
    base.grid.clearance_lattice()
    patch = np.full((4, 6), 100, dtype=np.int8)
    upd = base.updated(300, 40, patch)
    whole = v.copy()
    whole[40:44, 300:306] = 100
    ref = Costmap(whole, 0.05, (1.0, 2.0), threshold=100, allow_unknown=True)
    assert np.array_equal(upd.values, whole) and np.array_equal(base.values, v)  # (a copy)
    assert np.array_equal(upd.grid.occupied, ref.grid.occupied)
    np.testing.assert_array_equal(upd.grid.clearance_lattice(), ref.grid.clearance_lattice())
    assert upd.grid.lattice_points_built < 0.5 * ref.grid.lattice_points_built
    assert np.array_equal(upd.costs.values, ref.costs.values)


def test_clearance_of_is_the_exact_distance_to_the_obstacle_squares():
    rng = np.random.default_rng(3)
    v = np.where(rng.random((60, 80)) < 0.03, 100, 0).astype(np.int8)
    v[:, :3] = 0
    cm = Costmap(v, 0.05, (-1.0, 0.5), threshold=100, allow_unknown=True)
    rows, cols = np.nonzero(v >= 100)
    for x, y in rng.uniform((-1.2, 0.3), (3.2, 3.7), size=(200, 2)):
        x0, y0 = -1.0 + cols * 0.05, 0.5 + rows * 0.05
        dx = np.maximum(np.maximum(x0 - x, x - x0 - 0.05), 0.0)
        dy = np.maximum(np.maximum(y0 - y, y - y0 - 0.05), 0.0)
        assert cm.clearance_of(x, y) == pytest.approx(float(np.hypot(dx, dy).min()), abs=1e-12)
    one = np.zeros((100, 100), np.int8)
    one[2, 3] = 100  # beyond the lattice's cap (2 m) from the far corner
    far = Costmap(one, 0.05, (0.0, 0.0), threshold=100, allow_unknown=True)
    assert far.clearance_of(4.9, 4.9) == pytest.approx(float(np.hypot(4.9 - 0.2, 4.9 - 0.15)))
    empty = Costmap(np.zeros((5, 5), np.int8), 0.1, (0, 0), threshold=100, allow_unknown=True)
    assert empty.clearance_of(0.2, 0.2) == float("inf")


def test_a_prepared_costmap_plans_the_same_paths_with_its_route_structures_built_ahead():
    from scipy import ndimage

    h, w = 400, 420  # one free component above COARSE_ABOVE_CELLS: the block search runs
    lethal = np.zeros((h, w), bool)
    lethal[::80, :] = True
    lethal[:, ::70] = True
    for c in range(20, w, 70):  # doors 0.75 m wide in the walls along the rows
        lethal[::80, c:c + 15] = False
    for r in range(30, h, 80):  # ... and in those along the columns
        lethal[r:r + 15, ::70] = False
    d = ndimage.distance_transform_edt(~lethal)
    values = np.where(d <= 3, 99, np.clip(np.round(60 * (8 - d) / 5), 0, 60)).astype(np.int8)
    values[lethal] = 100
    s = settings(robot_radius=0.12, seed=4, planning_process=False)  # (plans in this process)
    out = []
    for ahead in (False, True):
        cm = Costmap(values, RES, (0.0, 0.0), threshold=100, allow_unknown=True)
        session = PlannerSession()
        if ahead:
            session.prepare_costmap(cm, s)
            kept = cm.grid.kept_margins()
            assert len(kept) == 1 and next(iter(kept.values())).cost_blocks_kept
        session.set_costmap(cm)
        req = session.request((18.5, 17.0, None), s, start=(1.5, 1.5, None))
        res = plan(req.scene, **req.plan_kwargs)
        assert res.success
        if ahead:  # the plan used what was built ahead
            assert cm.grid.kept_margins().keys() == kept.keys()
        out.append(res)
    np.testing.assert_array_equal(out[0].path, out[1].path)


@pytest.mark.parametrize("elsewhere", [False, True])
def test_use_costmap_prepares_a_new_costmap_and_skips_one_with_the_same_obstacles(elsewhere):
    # the plans in a planning process: only what checking starts, goals and paths needs here
    s = settings(robot_radius=0.12, planning_process=elsewhere)
    session = PlannerSession()
    first = Costmap(room_costmap(), RES, (0.0, 0.0), threshold=100, allow_unknown=True)
    assert session.use_costmap(first, s) and session.costmap is first
    built = first.grid.built()
    assert {"lattice", "squares", "square_tree"} <= built  # built ahead
    assert bool(first.grid.kept_margins()) is not elsewhere  # the routes where plans run
    same = Costmap(room_costmap(), RES, (0.0, 0.0), threshold=100, allow_unknown=True)
    assert not session.use_costmap(same, s) and session.costmap is first
    assert "lattice" not in same.grid.built()  # nothing built for it
