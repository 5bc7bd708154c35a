"""planner_node over real DDS, from a separate process: topics, service, action, parameters."""

import math
import time

import pytest
from ros_harness import (
    Client,
    NodeProcess,
    latched_qos,
    obstacle_array,
    polyline_clearance,
    get_parameter,
    pose,
    require_ros,
    running_action,
    set_parameters,
    yaw_of,
)

require_ros()

from mpa_planner_msgs.action import ComputePath  # noqa: E402
from mpa_planner_msgs.msg import ObstacleArray, PlannerStatus  # noqa: E402
from mpa_planner_msgs.srv import IsPathValid, PlanPath  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

CIRCLES = [(2.0, 2.0, 0.8), (3.5, 4.5, 0.7), (5.5, 3.0, 0.6)]
SQUARE = [(6.0, 6.0), (7.0, 6.0), (7.0, 7.0), (6.0, 7.0)]  # circumscribed: (6.5, 6.5), r = 0.7071
MARGIN = 0.15  # robot_radius 0.1 + safety_distance 0.05
ALL = CIRCLES + [(6.5, 6.5, math.sqrt(0.5))]


@pytest.fixture(scope="module")
def ros():
    client = Client()
    # Obstacles published (latched) BEFORE the node exists: transient_local must still deliver
    # them.
    obs_pub = client.node.create_publisher(ObstacleArray, "obstacles", latched_qos())
    obs_pub.publish(obstacle_array(CIRCLES, [SQUARE]))
    node = NodeProcess({"robot_radius": 0.1, "safety_distance": 0.05, "scene": "", "seed": 3})
    c = client
    c.paths, c.statuses, c.markers = [], [], []
    c.node.create_subscription(Path, "plan", c.paths.append, latched_qos())
    c.node.create_subscription(PlannerStatus, "plan_status", c.statuses.append, 10)
    c.node.create_subscription(MarkerArray, "planner_markers", c.markers.append, latched_qos())
    c.goal_pub = c.node.create_publisher(PoseStamped, "goal_pose", 10)
    c.start_pub = c.node.create_publisher(PoseStamped, "start_pose", 10)
    c.obs_pub = obs_pub
    c.set_params = c.node.create_client(SetParameters, "/planner_node/set_parameters")
    c.get_params = c.node.create_client(GetParameters, "/planner_node/get_parameters")
    c.plan_srv = c.node.create_client(PlanPath, "plan_path")
    c.valid_srv = c.node.create_client(IsPathValid, "is_path_valid")
    c.action = ActionClient(c.node, ComputePath, "compute_path")
    assert c.spin_until(
        lambda: c.goal_pub.get_subscription_count() > 0
        and c.plan_srv.service_is_ready()
        and c.set_params.service_is_ready(),
        20,
    ), node.output
    assert c.action.wait_for_server(timeout_sec=10)
    assert c.spin_until(lambda: c.start_pub.get_subscription_count() > 0, 10)
    c.start_pub.publish(pose(0.0, 0.0))
    c.spin_for(0.5)
    yield c
    client.close()
    node.stop()


_set = set_parameters


def _get(ros, name):
    v = get_parameter(ros, name)
    return {
        ParameterType.PARAMETER_INTEGER: v.integer_value,
        ParameterType.PARAMETER_STRING: v.string_value,
        ParameterType.PARAMETER_DOUBLE: v.double_value,
    }.get(v.type, v)


def _goal_and_wait(ros, x, y, yaw=None, timeout=15):
    n_paths, n_status = len(ros.paths), len(ros.statuses)
    ros.goal_pub.publish(pose(x, y, yaw))
    assert ros.spin_until(lambda: len(ros.statuses) > n_status, timeout)
    st = ros.statuses[n_status]
    if st.success:
        assert ros.spin_until(lambda: len(ros.paths) > n_paths, 5)
    return st, (ros.paths[-1] if len(ros.paths) > n_paths else None)


def test_goal_gives_collision_free_path(ros):
    st, path = _goal_and_wait(ros, 8.0, 8.0, yaw=0.7)
    assert st.success and st.error_code == PlannerStatus.NONE, st.error_msg
    assert path.header.frame_id == "map"
    stamp = path.header.stamp.sec + 1e-9 * path.header.stamp.nanosec
    assert abs(stamp - time.time()) < 30
    pts = [(p.pose.position.x, p.pose.position.y) for p in path.poses]
    assert len(pts) >= 100
    assert pts[0] == pytest.approx((0.0, 0.0), abs=1e-12) and pts[-1] == pytest.approx(
        (8.0, 8.0), abs=1e-12
    )
    # the polyline a controller follows keeps the margin from every obstacle, polygons included
    assert polyline_clearance(pts, ALL) >= MARGIN - 1e-9
    assert st.min_clearance >= MARGIN
    # poses face along the path; the last one has the goal's orientation
    for i in range(1, len(pts) - 1, 25):
        ex = math.atan2(pts[i + 1][1] - pts[i - 1][1], pts[i + 1][0] - pts[i - 1][0])
        assert abs(math.remainder(yaw_of(path.poses[i].pose.orientation) - ex, 2 * math.pi)) < 1e-6
    assert yaw_of(path.poses[-1].pose.orientation) == pytest.approx(0.7, abs=1e-9)
    length = sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:]))
    assert abs(length - st.length) < 0.01 and st.length >= math.dist((0, 0), (8, 8))
    assert st.algorithm == "mpa" and st.evaluations > 0 and st.planning_time > 0


def test_markers_show_obstacles_margins_and_middle_points(ros):
    assert ros.spin_until(
        lambda: any(any(m.ns == "middle_points" for m in a.markers) for a in ros.markers), 5
    )
    last = ros.markers[-1]
    obs = [m for m in last.markers if m.ns == "obstacles"]
    margins = [m for m in last.markers if m.ns == "margins"]
    assert len(obs) == len(margins) == 4
    assert sorted(round(m.scale.x / 2, 6) for m in obs) == sorted(round(r, 6) for _, _, r in ALL)
    assert sorted(round(m.scale.x / 2, 6) for m in margins) == sorted(
        round(r + MARGIN, 6) for _, _, r in ALL
    )


def test_preemption_latest_goal_wins(ros):
    assert all(r.successful for r in _set(ros, max_iterations=6000))
    try:
        n_paths, n_status = len(ros.paths), len(ros.statuses)
        ros.goal_pub.publish(pose(8.0, 1.0))
        ros.spin_for(0.3)
        ros.goal_pub.publish(pose(1.0, 8.0))
        assert ros.spin_until(lambda: len(ros.statuses) >= n_status + 2, 30)
        first, second = ros.statuses[n_status], ros.statuses[n_status + 1]
        assert first.error_code == PlannerStatus.PREEMPTED and not first.success
        assert second.success, second.error_msg
        ros.spin_for(0.3)
        new_paths = ros.paths[n_paths:]
        assert len(new_paths) == 1  # the preempted plan published no path
        end = new_paths[0].poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx((1.0, 8.0))
    finally:
        assert all(r.successful for r in _set(ros, max_iterations=150))


def test_plan_path_service(ros):
    req = PlanPath.Request(start=pose(1.0, -1.0), goal=pose(7.5, 5.0), use_start=True)
    res = ros.wait_future(ros.plan_srv.call_async(req))
    assert res.status.success, res.status.error_msg
    p = res.path.poses
    assert (p[0].pose.position.x, p[0].pose.position.y) == pytest.approx((1.0, -1.0))
    assert (p[-1].pose.position.x, p[-1].pose.position.y) == pytest.approx((7.5, 5.0))
    bad = PlanPath.Request(start=pose(0.0, 0.0), goal=pose(float("nan"), 1.0), use_start=False)
    res = ros.wait_future(ros.plan_srv.call_async(bad))
    assert not res.status.success and res.status.error_code == PlannerStatus.INVALID_INPUT
    assert "goal.pose.position.x=nan" in res.status.error_msg
    # use_start=False plans from the node's current start (0, 0)
    res = ros.wait_future(
        ros.plan_srv.call_async(PlanPath.Request(goal=pose(6.0, 1.0), use_start=False))
    )
    assert res.status.success and res.path.poses[0].pose.position.x == pytest.approx(0.0)


def test_action_feedback_and_result(ros):
    feedback = []
    goal = ComputePath.Goal(goal=pose(8.0, 8.0), use_start=False)
    gh = ros.wait_future(
        ros.action.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f.feedback))
    )
    assert gh.accepted
    result = ros.wait_future(gh.get_result_async(), 20).result
    assert result.status.success, result.status.error_msg
    assert len(result.path.poses) > 10
    # the plan topic (published as CDR bytes) carries the very path of the result
    assert ros.spin_until(lambda: ros.paths and ros.paths[-1] == result.path, 5)
    assert len(feedback) >= 3
    its = [f.iteration for f in feedback]
    assert its == list(range(0, its[-1] + 1, 10))  # every feedback_every-th iteration, none lost
    finite = [f for f in feedback if math.isfinite(f.best_cost)]
    assert finite and all(f.best_length >= math.dist((0, 0), (8, 8)) - 1e-9 for f in finite)


def _long_action(ros):
    """Send a compute_path goal that plans for seconds; return its handle once feedback flows."""
    return running_action(ros, ComputePath.Goal(goal=pose(8.0, 8.0)))[0]


def test_action_cancel(ros):
    assert all(r.successful for r in _set(ros, max_iterations=20000))
    try:
        gh = _long_action(ros)
        t0 = time.monotonic()
        cancel = ros.wait_future(gh.cancel_goal_async())
        assert len(cancel.goals_canceling) == 1
        res = ros.wait_future(gh.get_result_async(), 10)
        assert time.monotonic() - t0 < 2.0
        from action_msgs.msg import GoalStatus

        assert res.status == GoalStatus.STATUS_CANCELED
        assert res.result.status.error_code == PlannerStatus.CANCELED
    finally:
        assert all(r.successful for r in _set(ros, max_iterations=150))


def test_new_goal_aborts_running_action(ros):
    assert all(r.successful for r in _set(ros, max_iterations=20000))
    try:
        gh = _long_action(ros)
        ros.goal_pub.publish(pose(8.0, 1.0))
        res = ros.wait_future(gh.get_result_async(), 10)
        from action_msgs.msg import GoalStatus

        assert res.status == GoalStatus.STATUS_ABORTED
        assert res.result.status.error_code == PlannerStatus.PREEMPTED
    finally:
        assert all(r.successful for r in _set(ros, max_iterations=150))
    # the long topic plan (8, 1) is still running: preempt it with a short one and wait for both
    # statuses
    n_status = len(ros.statuses)
    ros.goal_pub.publish(pose(8.0, 8.0))
    assert ros.spin_until(lambda: len(ros.statuses) >= n_status + 2, 15)
    assert [s.error_code for s in ros.statuses[n_status:n_status + 2]] == [
        PlannerStatus.PREEMPTED,
        PlannerStatus.NONE,
    ]


def test_runtime_parameters(ros):
    assert _set(ros, num_agents=12)[0].successful
    assert _get(ros, "num_agents") == 12
    st, _ = _goal_and_wait(ros, 8.0, 8.0)
    assert st.success
    for name, value, words in [
        ("algorithm", "ga", "algorithm='ga'"),
        ("num_agents", 1, ""),
        ("bounds", [5.0, -5.0, -1.0, 1.0], "xmin < xmax"),
        ("global_frame", "", "global_frame"),
        ("scene", "9z", "scene='9z'"),
        ("penalty", -3.0, ""),
    ]:
        res = _set(ros, **{name: value})[0]
        assert not res.successful and res.reason, name
        assert words in res.reason
    assert (
        _get(ros, "algorithm") == "mpa"
        and _get(ros, "num_agents") == 12
        and _get(ros, "global_frame") == "map"
    )
    assert _set(ros, algorithm="pso")[0].successful
    st, _ = _goal_and_wait(ros, 8.0, 8.0)
    assert st.success and st.algorithm == "pso"
    assert _set(ros, algorithm="mpa", num_agents=20)[0].successful


def test_is_path_valid(ros):
    ok_path = ros.paths[-1]
    res = ros.wait_future(ros.valid_srv.call_async(IsPathValid.Request(path=ok_path)))
    assert res.is_valid and res.first_invalid_index == -1 and res.min_clearance >= 0.0
    blocked = Path()
    blocked.header.frame_id = "map"
    blocked.poses = [
        pose(0, 0),
        pose(1.0, 1.0),
        pose(3.0, 3.0),
        pose(8.0, 8.0),
    ]  # crosses (2, 2, 0.8)
    res = ros.wait_future(ros.valid_srv.call_async(IsPathValid.Request(path=blocked)))
    assert not res.is_valid and res.first_invalid_index == 1 and res.min_clearance < 0


def test_replan_when_obstacle_blocks_last_path(ros):
    st, path = _goal_and_wait(ros, 8.0, 8.0)
    assert st.success
    mid = path.poses[len(path.poses) // 2].pose.position
    n_paths = len(ros.paths)
    ros.obs_pub.publish(obstacle_array(CIRCLES + [(mid.x, mid.y, 0.3)], [SQUARE]))
    assert ros.spin_until(lambda: len(ros.paths) > n_paths, 10)
    new = [(p.pose.position.x, p.pose.position.y) for p in ros.paths[-1].poses]
    assert new[-1] == pytest.approx((8.0, 8.0))
    assert polyline_clearance(new, ALL + [(mid.x, mid.y, 0.3)]) >= MARGIN - 1e-9
    # obstacles that leave the path valid: nothing new is published
    n_paths = len(ros.paths)
    ros.obs_pub.publish(
        obstacle_array(CIRCLES + [(mid.x, mid.y, 0.3), (-8.0, -8.0, 0.5)], [SQUARE])
    )
    ros.spin_for(1.0)
    assert len(ros.paths) == n_paths
    ros.obs_pub.publish(obstacle_array(CIRCLES, [SQUARE]))
    ros.spin_for(0.5)
