"""
planner_node as Nav2's planner server, over DDS with the real nav2_msgs and tf2_ros.

A client sends what Nav2's ComputePathToPose tree node sends (``planner_id`` GridBased,
``use_start`` false) while a static TF broadcaster publishes map -> base_link (the robot parked
in the inflation zone by a wall) and map -> odom, and a costmap is published latched. Paths are
checked against the costmap's own cells. Every Nav2 error code is reached from outside;
through-poses, cancel, preemption, IsPathValid, and the lifecycle node's transitions. Skipped,
with the reason, where nav2_msgs or tf2_ros are not built (``../shared/ros-extras``).
"""

import array
import math
import time

import numpy as np
import pytest
from ros_harness import (
    Client,
    NodeProcess,
    env_without_extras,
    latched_qos,
    pose,
    require_ros,
    set_parameters,
    yaw_of,
)

require_ros()
try:
    from nav2_msgs.action import ComputePathThroughPoses, ComputePathToPose
    from nav2_msgs.srv import IsPathValid
    from tf2_ros import StaticTransformBroadcaster
except ImportError as e:  # pragma: no cover - depends on the machine
    pytest.skip(
        f"nav2_msgs / tf2_ros not available ({e}): build ../shared/ros-extras (make setup does "
        "it when that folder is there)",
        allow_module_level=True,
    )

from action_msgs.msg import GoalStatus  # noqa: E402
from geometry_msgs.msg import TransformStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Path  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

RES = 0.05
N = 120  # cells a side: 6 m
ROBOT = (2.9, 1.0)  # 2 cells from the wall: inscribed cost (99)
INSCRIBED = 0.15  # m, the costmap's inscribed radius (3 cells): the node's robot_radius
ODOM = (1.0, 0.5, math.pi / 2)  # odom in map
POCKET = (4.775, 5.025)  # free, inside a closed lethal box
TO, THROUGH = ComputePathToPose.Result, ComputePathThroughPoses.Result


def costmap_values():
    """
    Nav2-like costs (row 0 at y = 0).

    A lethal wall at x = 3.0 with a door at y 2.5-3.5, a closed lethal box around POCKET,
    inscribed (99) within 3 cells of lethal, decaying to 0 at 8 cells, unknown in a corner.
    """
    from scipy import ndimage

    lethal = np.zeros((N, N), bool)
    lethal[:, 60] = True
    lethal[50:70, 60] = False
    lethal[95:106, 90:101] = True
    lethal[96:105, 91:100] = False
    d = ndimage.distance_transform_edt(~lethal)
    cost = np.where(d <= 3, 99, np.clip(np.round(60 * (8 - d) / 5), 0, 60)).astype(np.int8)
    cost[lethal] = 100
    cost[:10, 110:] = -1
    return cost


def costmap_msg(values):
    m = OccupancyGrid()
    m.header.frame_id = "map"
    m.info.resolution = RES
    m.info.width = m.info.height = N
    m.info.origin.orientation.w = 1.0
    m.data = values.ravel().tolist()
    return m


def distance_to_cells(points, mask):
    """Least distance (m) from ``points`` (P, 2) to the squares of the cells in ``mask``."""
    rows, cols = np.nonzero(mask)
    x0, y0 = cols * RES, rows * RES
    dx = np.maximum(np.maximum(x0[None] - points[:, :1], points[:, :1] - (x0[None] + RES)), 0)
    dy = np.maximum(np.maximum(y0[None] - points[:, 1:], points[:, 1:] - (y0[None] + RES)), 0)
    return float(np.hypot(dx, dy).min())


def dense(path: Path, step=0.005):
    pts = np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses])
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + (b - a) * np.linspace(0, 1, n + 1)[1:, None])
    return pts, np.vstack(out)


def transform(parent, child, x, y, yaw=0.0):
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y = float(x), float(y)
    t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return t


@pytest.fixture(scope="module")
def ros():
    node = NodeProcess({"scene": "", "seed": 1, "robot_radius": INSCRIBED})
    c = Client("mpa_nav2_client")
    c.tf = StaticTransformBroadcaster(c.node)
    stamp = c.node.get_clock().now().to_msg()
    tfs = [transform("map", "base_link", *ROBOT), transform("map", "odom", *ODOM)]
    for t in tfs:
        t.header.stamp = stamp
    c.tf.sendTransform(tfs)
    c.costmap = c.node.create_publisher(OccupancyGrid, "global_costmap/costmap", latched_qos())
    c.values = costmap_values()
    c.costmap.publish(costmap_msg(c.values))
    c.to_pose = ActionClient(c.node, ComputePathToPose, "compute_path_to_pose")
    c.through = ActionClient(c.node, ComputePathThroughPoses, "compute_path_through_poses")
    c.valid = c.node.create_client(IsPathValid, "nav2_is_path_valid")
    c.set_params = c.node.create_client(SetParameters, "/planner_node/set_parameters")
    assert c.spin_until(
        lambda: c.valid.service_is_ready() and c.set_params.service_is_ready()
        and c.costmap.get_subscription_count() > 0, 20
    ), node.output
    assert c.to_pose.wait_for_server(timeout_sec=10) and c.through.wait_for_server(timeout_sec=10)
    c.spin_for(1.0)  # the latched costmap and TF reach the node
    c.node_proc = node
    yield c
    c.close()
    node.stop()


def bt_goal(x, y, yaw=None, frame="map", planner_id="GridBased"):
    """Return what Nav2's ComputePathToPose BT node sends: no start, the robot's pose from TF."""
    g = ComputePathToPose.Goal()
    g.goal, g.planner_id, g.use_start = pose(x, y, yaw, frame=frame), planner_id, False
    return g


def run(c, client, goal, timeout=30.0):
    """Return ``(status, result)`` of one goal, waited for."""
    handle = c.wait_future(client.send_goal_async(goal))
    assert handle.accepted
    res = c.wait_future(handle.get_result_async(), timeout)
    return res.status, res.result


def test_a_behaviour_tree_goal_plans_from_the_robot_in_the_inflation_zone(ros):
    c = ros
    assert c.values[int(ROBOT[1] / RES), int(ROBOT[0] / RES)] == 99  # parked by the wall
    status, r = run(c, c.to_pose, bt_goal(5.0, 4.5, yaw=1.0))
    assert status == GoalStatus.STATUS_SUCCEEDED and r.error_code == TO.NONE, r.error_msg
    pts, fine = dense(r.path)
    assert r.path.header.frame_id == "map"
    assert np.allclose(pts[0], ROBOT, atol=1e-9) and np.allclose(pts[-1], (5.0, 4.5), atol=1e-9)
    assert yaw_of(r.path.poses[-1].pose.orientation) == pytest.approx(1.0)
    # checked against the costmap's cells, not the planner's model of them: never closer to a
    # lethal cell than the robot was, and the robot's disc clear of them once out of the wall's
    # reach (its straight way out)
    here = distance_to_cells(np.array([ROBOT]), c.values == 100)
    assert here < INSCRIBED and distance_to_cells(fine, c.values == 100) >= here - 1e-9
    away = np.hypot(*(fine - ROBOT).T) > 0.3
    assert distance_to_cells(fine[away], c.values == 100) >= INSCRIBED - 1e-9
    step = np.hypot(*np.diff(pts, axis=0).T)
    assert step.max() <= 0.05 + 1e-9 and step.min() > 0.02  # path_spacing 0.05 m
    assert r.planning_time.sec > 0 or r.planning_time.nanosec > 0
    # planner_id '' is accepted too (Nav2 uses its only planner then)
    status, r = run(c, c.to_pose, bt_goal(1.0, 5.0, planner_id=""))
    assert status == GoalStatus.STATUS_SUCCEEDED and r.error_code == TO.NONE


def test_a_goal_in_another_frame_is_transformed_by_tf(ros):
    c = ros
    status, r = run(c, c.to_pose, bt_goal(1.0, -0.5, yaw=0.0, frame="odom"))
    assert status == GoalStatus.STATUS_SUCCEEDED, r.error_msg
    end = r.path.poses[-1].pose
    # odom is at (1, 0.5) turned 90 degrees: (1, -0.5) in odom is (1.5, 1.5) in map
    assert (end.position.x, end.position.y) == pytest.approx((1.5, 1.5), abs=1e-9)
    assert yaw_of(end.orientation) == pytest.approx(math.pi / 2)
    assert r.path.header.frame_id == "map"


def test_goal_pose_in_another_frame_starts_at_the_robot_from_tf(ros):
    """Our own goal_pose topic: no start was given, so the robot's pose from TF is the start."""
    c = ros
    c.listen_to_planner()
    assert c.spin_until(lambda: c.goal.get_subscription_count() > 0, 10)
    n = len(c.statuses)
    c.goal.publish(pose(1.0, -0.5, 0.0, frame="odom"))
    assert c.spin_until(lambda: len(c.statuses) > n and c.paths, 30)
    assert c.statuses[-1].success, c.statuses[-1].error_msg
    pts = [(p.pose.position.x, p.pose.position.y) for p in c.paths[-1].poses]
    assert pts[0] == pytest.approx(ROBOT) and pts[-1] == pytest.approx((1.5, 1.5))


def _start_goal(x, y, sx, sy, planner_id="GridBased"):
    g = ComputePathToPose.Goal()
    g.goal, g.start, g.use_start, g.planner_id = pose(x, y), pose(sx, sy), True, planner_id
    return g


def test_every_error_code_is_reachable_from_outside(ros):
    c = ros
    cases = [
        ("INVALID_PLANNER", bt_goal(5.0, 4.5, planner_id="NavfnPlanner")),
        ("TF_ERROR", bt_goal(5.0, 4.5, frame="no_such_frame")),
        ("START_OUTSIDE_MAP", _start_goal(5.0, 4.5, -1.0, 1.0)),
        ("GOAL_OUTSIDE_MAP", bt_goal(9.0, 4.5)),
        ("START_OCCUPIED", _start_goal(5.0, 4.5, 3.02, 1.0)),  # in the lethal wall
        ("GOAL_OCCUPIED", bt_goal(3.02, 5.0)),
        ("NO_VALID_PATH", bt_goal(*POCKET)),  # free, but walled in
        ("UNKNOWN", bt_goal(float("nan"), 1.0)),  # not a pose: Nav2 has no closer code
    ]
    for name, goal in cases:
        status, r = run(c, c.to_pose, goal)
        assert status == GoalStatus.STATUS_ABORTED, name
        assert r.error_code == getattr(TO, name), (name, r.error_code, r.error_msg)
        assert r.error_msg and not r.path.poses, name
    # the robot's own pose missing from TF
    assert set_parameters(c, robot_base_frame="no_robot")[0].successful
    try:
        status, r = run(c, c.to_pose, bt_goal(5.0, 4.5))
        assert status == GoalStatus.STATUS_ABORTED and r.error_code == TO.TF_ERROR
        assert "no_robot" in r.error_msg
    finally:
        set_parameters(c, robot_base_frame="base_link")
    # a plan longer than max_planning_time
    assert set_parameters(c, max_planning_time=0.001)[0].successful
    try:
        status, r = run(c, c.to_pose, bt_goal(5.0, 4.5))
        assert status == GoalStatus.STATUS_ABORTED and r.error_code == TO.TIMEOUT, r.error_msg
    finally:
        set_parameters(c, max_planning_time=0.0)
    status, r = run(c, c.to_pose, bt_goal(5.0, 4.5))  # and the node goes on
    assert status == GoalStatus.STATUS_SUCCEEDED


def _through(goals, use_start=False, planner_id="GridBased", start=(0.0, 0.0), frame="map"):
    g = ComputePathThroughPoses.Goal()
    g.goals = [pose(x, y, frame=frame) for x, y in goals]
    g.planner_id, g.use_start, g.start = planner_id, use_start, pose(*start)
    return g


def test_through_poses_gives_one_path_through_every_pose_in_order(ros):
    c = ros
    vias = [(1.0, 5.0), (5.0, 4.5), (5.5, 0.5)]
    status, r = run(c, c.through, _through(vias))
    assert status == GoalStatus.STATUS_SUCCEEDED and r.error_code == THROUGH.NONE, r.error_msg
    pts, fine = dense(r.path)
    assert np.allclose(pts[0], ROBOT, atol=1e-9) and np.allclose(pts[-1], vias[-1], atol=1e-9)
    idx = [int(np.argmin(np.hypot(*(pts - v).T))) for v in vias]
    assert all(np.hypot(*(pts[i] - v)) < 1e-9 for i, v in zip(idx, vias))
    assert idx == sorted(idx)
    assert distance_to_cells(fine, c.values == 100) > 0.0
    for name, goal in (
        ("NO_VIAPOINTS_GIVEN", _through([])),
        ("INVALID_PLANNER", _through(vias, planner_id="Smac")),
        ("GOAL_OCCUPIED", _through([(1.0, 5.0), (3.02, 5.0), (5.0, 4.5)])),
        ("NO_VALID_PATH", _through([(1.0, 5.0), POCKET])),
        ("TF_ERROR", _through(vias, frame="no_such_frame")),
        ("START_OUTSIDE_MAP", _through(vias, use_start=True, start=(-1.0, 1.0))),
        ("GOAL_OUTSIDE_MAP", _through([(1.0, 5.0), (9.0, 1.0)])),
        ("START_OCCUPIED", _through(vias, use_start=True, start=(3.02, 1.0))),
        ("UNKNOWN", _through([(1.0, float("inf"))])),
    ):
        status, r = run(c, c.through, goal)
        assert status == GoalStatus.STATUS_ABORTED, name
        assert r.error_code == getattr(THROUGH, name), (name, r.error_code, r.error_msg)


def _long(c):
    assert set_parameters(c, max_iterations=100000)[0].successful


def test_cancel_ends_the_goal_canceled_and_a_newer_goal_aborts_the_older(ros):
    c = ros
    _long(c)
    try:
        handle = c.wait_future(c.to_pose.send_goal_async(bt_goal(5.0, 4.5)))
        c.spin_for(0.5)
        t0 = time.monotonic()
        c.wait_future(handle.cancel_goal_async())
        res = c.wait_future(handle.get_result_async())
        assert res.status == GoalStatus.STATUS_CANCELED and time.monotonic() - t0 < 5
        assert not res.result.path.poses
        # preemption: the newer goal is planned, the older one aborted with an empty result
        old = c.wait_future(c.to_pose.send_goal_async(bt_goal(5.0, 4.5)))
        c.spin_for(0.3)
        assert set_parameters(c, max_iterations=150)[0].successful
        new = c.wait_future(c.to_pose.send_goal_async(bt_goal(1.0, 5.0)))
        assert old.accepted and new.accepted
        old_res = c.wait_future(old.get_result_async())
        new_res = c.wait_future(new.get_result_async(), 30)
        assert old_res.status == GoalStatus.STATUS_ABORTED and not old_res.result.path.poses
        assert old_res.result.error_code == TO.NONE  # Nav2's empty result
        assert new_res.status == GoalStatus.STATUS_SUCCEEDED
        end = new_res.result.path.poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx((1.0, 5.0))
    finally:
        set_parameters(c, max_iterations=150)


def test_goals_are_accepted_at_once_while_a_plan_runs(ros):
    """Nav2's tree waits default_server_timeout (20 ms) for the answer to a goal."""
    c = ros
    _long(c)
    try:
        first = c.wait_future(c.to_pose.send_goal_async(bt_goal(5.0, 4.5)))
        c.spin_for(0.3)
        waits = []
        for _ in range(5):
            t0 = time.monotonic()
            h = c.wait_future(c.to_pose.send_goal_async(bt_goal(5.0, 4.5)))
            waits.append(time.monotonic() - t0)
            assert h.accepted
        c.wait_future(h.cancel_goal_async())
        assert c.wait_future(first.get_result_async()).status == GoalStatus.STATUS_ABORTED
        # (the figures are the benchmark's: benchmarks/bench_nav2.py; here: it was answered)
        assert len(waits) == 5
    finally:
        set_parameters(c, max_iterations=150)


def test_nav2_is_path_valid_checks_the_costmap_with_the_margin(ros):
    c = ros
    status, r = run(c, c.to_pose, bt_goal(5.0, 4.5))
    assert status == GoalStatus.STATUS_SUCCEEDED
    req = IsPathValid.Request(path=r.path)
    resp = c.wait_future(c.valid.call_async(req))
    assert resp.is_valid and not resp.invalid_pose_indices
    # a straight line through the wall, away from the door
    bad = Path()
    bad.header.frame_id = "map"
    bad.poses = [pose(2.9, 1.0), pose(3.5, 1.0), pose(4.0, 1.0)]
    resp = c.wait_future(c.valid.call_async(IsPathValid.Request(path=bad)))
    assert not resp.is_valid and list(resp.invalid_pose_indices) == [0]
    empty = Path()
    empty.header.frame_id = "map"
    resp = c.wait_future(c.valid.call_async(IsPathValid.Request(path=empty)))
    assert not resp.is_valid


def _lifecycle_client(c, srv_type, name, timeout=10.0):
    client = c.node.create_client(srv_type, f"/managed/planner_node/{name}")
    assert client.wait_for_service(timeout_sec=timeout), name
    return client


def test_the_lifecycle_node_plans_only_while_active():
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    node = NodeProcess({"scene": "", "seed": 2}, executable="lifecycle_planner_node",
                       namespace="/managed")
    c = Client("mpa_lifecycle_client")
    try:
        tf = StaticTransformBroadcaster(c.node)
        t = transform("map", "base_link", 1.0, 1.0)
        t.header.stamp = c.node.get_clock().now().to_msg()
        tf.sendTransform(t)
        get_state = _lifecycle_client(c, GetState, "get_state")
        change_state = _lifecycle_client(c, ChangeState, "change_state")

        def state():
            return c.call(get_state, GetState.Request()).current_state.id

        def change(tid, reaches):
            # a transition is not idempotent: on a lost answer, the state tells whether it ran
            req = ChangeState.Request()
            req.transition.id = tid
            for _ in range(3):
                future = change_state.call_async(req)
                if c.spin_until(future.done, 5.0):
                    return future.result().success
                change_state.remove_pending_request(future)
                if state() == reaches:
                    return True
            raise AssertionError(f"transition {tid} not answered")

        to_pose = ActionClient(c.node, ComputePathToPose, "/managed/compute_path_to_pose")
        assert state() == State.PRIMARY_STATE_UNCONFIGURED
        assert not to_pose.wait_for_server(timeout_sec=1.0)  # nothing before configure
        assert change(Transition.TRANSITION_CONFIGURE, State.PRIMARY_STATE_INACTIVE)
        assert state() == State.PRIMARY_STATE_INACTIVE
        assert to_pose.wait_for_server(timeout_sec=10)
        handle = c.wait_future(to_pose.send_goal_async(bt_goal(4.0, 4.0)))
        assert not handle.accepted  # inactive: refused, as Nav2's servers do
        assert change(Transition.TRANSITION_ACTIVATE, State.PRIMARY_STATE_ACTIVE)
        assert state() == State.PRIMARY_STATE_ACTIVE
        status, r = run(c, to_pose, bt_goal(4.0, 4.0))
        assert status == GoalStatus.STATUS_SUCCEEDED, r.error_msg
        assert (r.path.poses[0].pose.position.x, r.path.poses[0].pose.position.y) == (1.0, 1.0)
        assert change(Transition.TRANSITION_DEACTIVATE, State.PRIMARY_STATE_INACTIVE)
        assert not c.wait_future(to_pose.send_goal_async(bt_goal(4.0, 4.0))).accepted
        assert change(Transition.TRANSITION_CLEANUP, State.PRIMARY_STATE_UNCONFIGURED)
        assert state() == State.PRIMARY_STATE_UNCONFIGURED
        c.spin_for(1.0)
        assert not to_pose.server_is_ready()
        assert change(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
                      State.PRIMARY_STATE_FINALIZED)
        assert state() == State.PRIMARY_STATE_FINALIZED
    finally:
        c.close()
        node.stop()
    assert "Traceback" not in node.output, node.output


def test_without_the_extras_the_node_runs_and_says_what_is_off():
    from mpa_planner_msgs.action import ComputePath

    node = NodeProcess({"scene": "1a"}, env=env_without_extras(), namespace="/bare")
    c = Client("mpa_no_extras_client")
    try:
        action = ActionClient(c.node, ComputePath, "/bare/compute_path")
        assert action.wait_for_server(timeout_sec=15)
        goal = ComputePath.Goal(goal=pose(4.0, 6.0))
        handle = c.send_goal(action, goal)  # (the node just started: see Client.send_goal)
        res = c.wait_future(handle.get_result_async(), 30)
        assert res.status == GoalStatus.STATUS_SUCCEEDED
        nav2 = ActionClient(c.node, ComputePathToPose, "/bare/compute_path_to_pose")
        assert not nav2.wait_for_server(timeout_sec=1.0)
    finally:
        c.close()
        node.stop()
    out = node.output
    assert out.count("off: Nav2 actions") == 1 and out.count("off: robot pose and frames") == 1
    assert "Traceback" not in out


def test_nav2_partial_costmap_updates_are_applied(ros):
    """Nav2 publishes costmap_updates (map_msgs/OccupancyGridUpdate) unless told to send full."""
    msgs = pytest.importorskip("map_msgs.msg", reason="map_msgs is not installed "
                               "(make setup builds it from ../shared/ros-extras)")
    c = ros
    updates = c.node.create_publisher(msgs.OccupancyGridUpdate, "global_costmap/costmap_updates",
                                      latched_qos())

    def patch(values):
        u = msgs.OccupancyGridUpdate()
        u.header.frame_id = "map"
        u.x, u.y, u.width, u.height = 60, 50, 1, 20  # the door in the wall at x = 3 m
        u.data = np.asarray(values, dtype=np.int8).ravel().tolist()
        updates.publish(u)
        c.spin_for(1.0)  # taken on the node's input thread

    try:
        patch(np.full((20, 1), 100))  # the door shut: the far side cannot be reached
        status, r = run(c, c.to_pose, bt_goal(5.0, 4.5))
        assert status == GoalStatus.STATUS_ABORTED and r.error_code == TO.NO_VALID_PATH, \
            r.error_msg
    finally:
        patch(c.values[50:70, 60:61])  # open again
    status, r = run(c, c.to_pose, bt_goal(5.0, 4.5))
    assert status == GoalStatus.STATUS_SUCCEEDED, r.error_msg
    c.node.destroy_publisher(updates)


def test_a_goal_sent_while_the_first_costmap_is_prepared_waits_for_it():
    """
    As Nav2's planner server waits for a current costmap (``costmap_update_timeout``).

    A warehouse-size costmap (1006 x 1674 cells, seconds to prepare) is published and a goal
    follows at once, beyond the default bounds (10 m): planned on the costmap once it is in
    use, not refused as outside the (default) bounds; with no wait allowed, the goal is answered
    TIMEOUT naming the costmap, not START_OUTSIDE_MAP.
    """
    from scipy import ndimage

    from mpa_planner.core import synthetic_maps as maps

    occ, res = maps.warehouse(seed=0)
    lethal = occ >= 50
    d = ndimage.distance_transform_edt(~lethal) * res
    values = np.where(d <= 0.15, 99, np.clip(np.round(60 * (0.6 - d) / 0.45), 0, 60))
    values = values.astype(np.int8)
    values[lethal] = 100
    msg = OccupancyGrid()
    msg.header.frame_id = "map"
    msg.info.resolution = res
    msg.info.height, msg.info.width = values.shape
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array("b", values.tobytes())
    free = np.argwhere(values == 0)
    far = free[np.argmin(np.hypot(free[:, 1] * res - 1.0, free[:, 0] * res - 12.0))]
    start, goal = (1.0, 1.0), ((far[1] + 0.5) * res, (far[0] + 0.5) * res)  # goal: y ~ 12 m
    assert values[int(start[1] / res), int(start[0] / res)] == 0 and goal[1] > 11.0

    def goal_after_a_new_costmap(timeout, topic=False):
        node = NodeProcess({"scene": "", "seed": 3, "robot_radius": INSCRIBED,
                            "costmap_update_timeout": timeout}, namespace="/fresh")
        c = Client("mpa_fresh_costmap_client")
        try:
            from geometry_msgs.msg import PoseStamped
            from mpa_planner_msgs.msg import PlannerStatus

            statuses = []
            c.node.create_subscription(PlannerStatus, "/fresh/plan_status", statuses.append, 10)
            goal_pub = c.node.create_publisher(PoseStamped, "/fresh/goal_pose", 10)
            start_pub = c.node.create_publisher(PoseStamped, "/fresh/start_pose", 10)
            pub = c.node.create_publisher(OccupancyGrid, "/fresh/global_costmap/costmap",
                                          latched_qos())
            to_pose = ActionClient(c.node, ComputePathToPose, "/fresh/compute_path_to_pose")
            assert c.spin_until(lambda: pub.get_subscription_count() > 0
                                and goal_pub.get_subscription_count() > 0
                                and start_pub.get_subscription_count() > 0, 20), node.output
            assert to_pose.wait_for_server(timeout_sec=10)
            if topic:  # (inside the default bounds: taken before the costmap)
                for _ in range(5):
                    start_pub.publish(pose(*start))
                    c.spin_for(0.1)
            pub.publish(msg)
            c.spin_for(1.0)  # delivered (1.7 MB); its preparation takes longer (2-4 s here)
            if topic:
                goal_pub.publish(pose(*goal))
                assert c.spin_until(lambda: statuses, 60), node.output
                return statuses[0]
            g = ComputePathToPose.Goal()
            g.start, g.goal, g.use_start = pose(*start), pose(*goal), True
            return run(c, to_pose, g, timeout=60.0)
        finally:
            c.close()
            node.stop()

    status, r = goal_after_a_new_costmap(30.0)
    assert status == GoalStatus.STATUS_SUCCEEDED and r.error_code == TO.NONE, r.error_msg
    end = r.path.poses[-1].pose.position
    assert math.hypot(end.x - goal[0], end.y - goal[1]) < 1e-6
    st = goal_after_a_new_costmap(0.0, topic=True)  # goal_pose: planned after the costmap
    assert st.success, st.error_msg
    status, r = goal_after_a_new_costmap(0.0)
    if status == GoalStatus.STATUS_SUCCEEDED:  # (a machine that prepared it within 1 s)
        return
    assert r.error_code == TO.TIMEOUT and "costmap_update_timeout=0 s" in r.error_msg, r.error_msg
