"""
Bad input never crashes the node.

Each is answered with its error code and the last good state stays.
"""

import math

import pytest
from ros_harness import (
    Client,
    NodeProcess,
    latched_qos,
    obstacle_array,
    polyline_clearance,
    pose,
    require_ros,
)

require_ros()

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped  # noqa: E402
from mpa_planner_msgs.action import ComputePath  # noqa: E402
from mpa_planner_msgs.msg import ObstacleArray, PlannerStatus  # noqa: E402
from mpa_planner_msgs.srv import PlanPath  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

GOOD = [(2.0, 2.0, 0.8), (4.0, 5.0, 0.6)]
P = PlannerStatus


@pytest.fixture(scope="module")
def ros():
    node = NodeProcess(
        {"scene": "", "max_obstacles": 4, "robot_radius": 0.2, "bounds": [-5.0, 10.0, -5.0, 10.0]}
    )
    c = Client("mpa_bad_input_client")
    c.listen_to_planner()
    c.start = c.node.create_publisher(PoseStamped, "start_pose", 10)
    c.initial = c.node.create_publisher(PoseWithCovarianceStamped, "initialpose", 10)
    c.obs = c.node.create_publisher(ObstacleArray, "obstacles", latched_qos())
    c.srv = c.node.create_client(PlanPath, "plan_path")
    c.action = ActionClient(c.node, ComputePath, "compute_path")
    assert c.spin_until(
        lambda: c.srv.service_is_ready()
        and c.goal.get_subscription_count() > 0
        and c.obs.get_subscription_count() > 0
        and c.start.get_subscription_count() > 0,
        20,
    ), node.output
    c.node_proc = node
    yield c
    c.close()
    node.stop()


def _expect(ros, publish, code, words):
    """Publish, then wait for a status with ``code`` (statuses still in flight are skipped)."""
    n = len(ros.statuses)
    publish()

    def answer():  # (a late status of an earlier step may come first: skipped)
        return next((s for s in ros.statuses[n:] if s.error_code == code and words in s.error_msg),
                    None)

    assert ros.spin_until(lambda: answer() is not None, 10), (
        f"no {code} with {words!r}: "
        f"{[(s.error_code, s.error_msg) for s in ros.statuses[n:]]}")
    st = answer()
    assert not st.success
    assert ros.node_proc.proc.poll() is None, ros.node_proc.output
    return st


def _plan_ok(ros, x=8.0, y=8.0):
    n, npaths = len(ros.statuses), len(ros.paths)
    ros.goal.publish(pose(x, y))
    assert ros.spin_until(
        lambda: any(s.success for s in ros.statuses[n:]) and len(ros.paths) > npaths, 15
    ), [(s.error_code, s.error_msg) for s in ros.statuses[n:]]
    return [(p.pose.position.x, p.pose.position.y) for p in ros.paths[-1].poses]


def test_no_start_yet(ros):
    _expect(ros, lambda: ros.goal.publish(pose(8, 8)), P.NO_START, "no start")


def test_setup_good_state(ros):
    assert ros.spin_until(lambda: ros.start.get_subscription_count() > 0, 10)
    ros.obs.publish(obstacle_array(GOOD))
    ros.start.publish(pose(0.0, 0.0))
    ros.spin_for(0.5)
    pts = _plan_ok(ros)
    assert pts[0] == pytest.approx((0, 0)) and polyline_clearance(pts, GOOD) >= 0.2 - 1e-9


@pytest.mark.parametrize("field", ["x", "y"])
def test_nan_and_inf_in_goal(ros, field):
    g = pose(8, 8)
    setattr(g.pose.position, field, float("nan"))
    _expect(ros, lambda: ros.goal.publish(g), P.INVALID_INPUT, f"goal.pose.position.{field}=nan")
    g = pose(8, 8)
    g.pose.orientation.z = float("inf")
    _expect(ros, lambda: ros.goal.publish(g), P.INVALID_INPUT, "orientation.z=inf")


def test_nan_in_start_keeps_old_start(ros):
    _expect(
        ros,
        lambda: ros.start.publish(pose(float("nan"), 0)),
        P.INVALID_INPUT,
        "start.pose.position.x=nan",
    )
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = "map"
    msg.pose.pose.position.x = float("-inf")
    _expect(ros, lambda: ros.initial.publish(msg), P.INVALID_INPUT, "start.pose.position.x=-inf")
    assert _plan_ok(ros)[0] == pytest.approx((0, 0))


def test_frame_mismatch(ros):
    _expect(ros, lambda: ros.goal.publish(pose(8, 8, frame="odom")), P.FRAME_MISMATCH, "'odom'")
    _expect(
        ros,
        lambda: ros.start.publish(pose(1, 1, frame="base_link")),
        P.FRAME_MISMATCH,
        "'base_link'",
    )
    _expect(
        ros,
        lambda: ros.obs.publish(obstacle_array([(1, 1, 1)], frame="odom")),
        P.FRAME_MISMATCH,
        "odom",
    )


def test_outside_bounds(ros):
    _expect(
        ros, lambda: ros.goal.publish(pose(12.0, 3.0)), P.GOAL_OUTSIDE_BOUNDS, "goal=(12.0, 3.0)"
    )
    _expect(
        ros,
        lambda: ros.start.publish(pose(-7.0, 0.0)),
        P.START_OUTSIDE_BOUNDS,
        "start=(-7.0, 0.0)",
    )


def test_occupied(ros):
    # (2.85, 2.0) is outside the circle (2, 2, 0.8) but inside it inflated by robot_radius 0.2
    _expect(
        ros, lambda: ros.goal.publish(pose(2.85, 2.0)), P.GOAL_OCCUPIED, "inflated by margin 0.2"
    )
    _expect(ros, lambda: ros.start.publish(pose(2.0, 2.5)), P.START_OCCUPIED, "obstacle 0")


def test_bad_obstacles_keep_old_ones(ros):
    _expect(
        ros,
        lambda: ros.obs.publish(obstacle_array([(1, 1, 0.0)])),
        P.INVALID_INPUT,
        "circles[0].radius",
    )
    _expect(
        ros,
        lambda: ros.obs.publish(obstacle_array([(1, 1, 0.5), (3, 3, -2.0)])),
        P.INVALID_INPUT,
        "circles[1].radius=-2.0",
    )
    _expect(
        ros,
        lambda: ros.obs.publish(obstacle_array([(float("nan"), 1, 0.5)])),
        P.INVALID_INPUT,
        "nan",
    )
    _expect(
        ros,
        lambda: ros.obs.publish(obstacle_array([(i, 0, 0.1) for i in range(5)])),
        P.TOO_MANY_OBSTACLES,
        "5 obstacles, more than max_obstacles=4",
    )
    _expect(
        ros, lambda: ros.obs.publish(obstacle_array(polygons=[[]])), P.INVALID_INPUT, "polygons[0]"
    )
    _expect(
        ros,
        lambda: ros.obs.publish(obstacle_array(polygons=[[(1, 1), (1, 1), (1, 1)]])),
        P.INVALID_INPUT,
        "polygons[0]",
    )
    # still the good obstacles: the path keeps away from them
    pts = _plan_ok(ros)
    assert polyline_clearance(pts, GOOD) >= 0.2 - 1e-9


def test_bad_service_and_action_requests(ros):
    res = ros.wait_future(
        ros.srv.call_async(PlanPath.Request(start=pose(0, 0), goal=pose(2.0, 2.0), use_start=True))
    )
    assert res.status.error_code == P.GOAL_OCCUPIED and len(res.path.poses) == 0
    res = ros.wait_future(
        ros.srv.call_async(
            PlanPath.Request(start=pose(0, 0, frame="odom"), goal=pose(8, 8), use_start=True)
        )
    )
    assert res.status.error_code == P.FRAME_MISMATCH
    assert ros.action.wait_for_server(timeout_sec=5)
    gh = ros.wait_future(ros.action.send_goal_async(ComputePath.Goal(goal=pose(math.inf, 0))))
    result = ros.wait_future(gh.get_result_async())
    from action_msgs.msg import GoalStatus

    assert result.status == GoalStatus.STATUS_ABORTED
    assert result.result.status.error_code == P.INVALID_INPUT


def test_still_serving_after_everything(ros):
    pts = _plan_ok(ros, 9.0, 3.0)
    assert pts[-1] == pytest.approx((9.0, 3.0))
    assert ros.node_proc.proc.poll() is None
