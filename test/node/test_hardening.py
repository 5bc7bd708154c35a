"""
planner_node under a user's habits.

Ordinary publishers, parallel queries, slips in parameter files, floods of bad input, questions it
cannot answer. Over DDS, the installed node in its own process.
"""

import math
import os
import subprocess
import tempfile
import time

import pytest
from ros_harness import (
    Background,
    Client,
    NodeProcess,
    node_executable,
    obstacle_array,
    get_parameter,
    pose,
    require_ros,
    running_action,
    set_parameters,
)

require_ros()

from action_msgs.msg import GoalStatus  # noqa: E402
from mpa_planner_msgs.action import ComputePath  # noqa: E402
from mpa_planner_msgs.msg import ObstacleArray, PlannerStatus  # noqa: E402
from mpa_planner_msgs.srv import IsPathValid, PlanPath  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402

P = PlannerStatus


@pytest.fixture(scope="module")
def ros():
    node = NodeProcess({"scene": "", "max_queued_queries": 1, "seed": 1})
    c = Client("mpa_hardening_client")
    c.listen_to_planner()
    # an ordinary publisher: reliable, volatile (what `ros2 topic pub` and most nodes use)
    c.obs = c.node.create_publisher(ObstacleArray, "obstacles", QoSProfile(depth=10))
    c.start = c.node.create_publisher(type(pose(0, 0)), "start_pose", 10)
    c.srv = c.node.create_client(PlanPath, "plan_path")
    c.valid = c.node.create_client(IsPathValid, "is_path_valid")
    c.set_params = c.node.create_client(SetParameters, "/planner_node/set_parameters")
    c.get_params = c.node.create_client(GetParameters, "/planner_node/get_parameters")
    c.action = ActionClient(c.node, ComputePath, "compute_path")
    assert c.spin_until(
        lambda: c.srv.service_is_ready()
        and c.valid.service_is_ready()
        and c.set_params.service_is_ready()
        and c.obs.get_subscription_count() > 0
        and c.start.get_subscription_count() > 0,
        20,
    ), node.output
    assert c.action.wait_for_server(timeout_sec=10)
    c.start.publish(pose(0.0, 0.0))
    c.spin_for(0.5)
    c.node_proc = node
    yield c
    c.close()
    node.stop()


_set = set_parameters
_get = get_parameter


def _straight(x0, y0, x1, y1, frame="map"):
    path = Path()
    path.header.frame_id = frame
    path.poses = [pose(x0, y0, frame=frame), pose(x1, y1, frame=frame)]
    return path


def test_obstacles_from_an_ordinary_publisher_arrive(ros):
    def ask():
        req = IsPathValid.Request(path=_straight(0, 0, 8, 0))
        return ros.wait_future(ros.valid.call_async(req))

    assert ask().is_valid
    ros.obs.publish(obstacle_array([(4.0, 0.0, 1.0)]))
    assert ros.spin_until(lambda: not ask().is_valid, 5), "volatile obstacles never arrived"
    res = ask()
    assert res.first_invalid_index == 0 and res.min_clearance == pytest.approx(-1.0)
    assert res.error_code == P.NONE
    ros.obs.publish(obstacle_array([(4.0, 3.0, 1.0)]))
    assert ros.spin_until(lambda: ask().is_valid, 5)
    assert ask().min_clearance == pytest.approx(2.0)


def test_is_path_valid_says_when_it_could_not_check(ros):
    cases = [
        (_straight(0, 0, 8, 0, frame="odom"), P.FRAME_MISMATCH, "'odom'"),
        (_straight(0, 0, float("nan"), 0), P.INVALID_INPUT, "poses[1]"),
        (Path(header=_straight(0, 0, 1, 1).header), P.INVALID_INPUT, "at least one pose"),
    ]
    for path, code, words in cases:
        res = ros.wait_future(ros.valid.call_async(IsPathValid.Request(path=path)))
        assert not res.is_valid and res.error_code == code and words in res.error_msg, res
        assert res.first_invalid_index == -1 and math.isnan(res.min_clearance)


def test_parallel_queries_each_get_their_own_plan(ros):
    calls = [
        PlanPath.Request(start=pose(0.0, -1.0), goal=pose(8.0, 1.0 + k), use_start=True)
        for k in range(2)
    ]
    futures = [ros.srv.call_async(r) for r in calls]
    answers = [ros.wait_future(f, 30) for f in futures]
    for k, a in enumerate(answers):
        assert a.status.success, (a.status.error_code, a.status.error_msg)
        end = a.path.poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx((8.0, 1.0 + k))


def test_a_query_neither_preempts_navigation_nor_is_preempted_and_a_full_queue_says_busy(ros):
    assert all(r.successful for r in _set(ros, max_iterations=3000))
    try:
        gh, _ = running_action(ros, ComputePath.Goal(goal=pose(8.0, 8.0)))
        q = [
            ros.srv.call_async(
                PlanPath.Request(start=pose(0.0, 0.0), goal=pose(6.0, 2.0 + k), use_start=True)
            )
            for k in range(3)
        ]
        # one running, one queued (bound 1): the one more (the calls are served in parallel, so
        # any of the three) is answered BUSY at once, before the other two have their plans
        assert ros.spin_until(lambda: any(f.done() for f in q), 10)
        first = [f for f in q if f.done()]
        assert len(first) == 1
        busy = first[0].result().status
        assert busy.error_code == P.BUSY and "already wait" in busy.error_msg
        assert busy.iterations == 0
        nav = ros.wait_future(gh.get_result_async(), 60)
        assert nav.status == GoalStatus.STATUS_SUCCEEDED, nav.result.status.error_msg
        for f in q:
            if f is not first[0]:
                st = ros.wait_future(f, 60).status
                assert st.success, (st.error_code, st.error_msg)
    finally:
        assert all(r.successful for r in _set(ros, max_iterations=150))


def test_start_equal_to_goal_is_answered_at_once(ros):
    res = ros.wait_future(
        ros.srv.call_async(
            PlanPath.Request(start=pose(1.0, 1.0), goal=pose(1.0, 1.0), use_start=True)
        )
    )
    assert res.status.success and res.status.length == 0.0 and res.status.iterations == 0
    assert res.status.evaluations == 0 and len(res.path.poses) == 2  # no optimiser ran


def test_a_canceled_plan_reports_its_work(ros):
    assert all(r.successful for r in _set(ros, max_iterations=20000))
    try:
        gh, feedback = running_action(ros, ComputePath.Goal(goal=pose(8.0, 8.0)), 3)
        ros.wait_future(gh.cancel_goal_async())
        res = ros.wait_future(gh.get_result_async(), 10)
        st = res.result.status
        assert res.status == GoalStatus.STATUS_CANCELED and st.error_code == P.CANCELED
        assert st.iterations >= feedback[-1].feedback.iteration > 0
        assert st.evaluations > st.iterations and st.planning_time > 0.0
    finally:
        assert all(r.successful for r in _set(ros, max_iterations=150))


def test_an_integer_for_a_double_is_accepted_and_read_only_parameters_refuse_changes(ros):
    assert _set(ros, penalty=50)[0].successful
    v = _get(ros, "penalty")
    assert v.type == ParameterType.PARAMETER_DOUBLE and v.double_value == 50.0
    assert _set(ros, penalty=100.0)[0].successful
    for name, value in (("robot_pose_topic", "other_odom"), ("robot_pose_type", "pose_stamped")):
        r = _set(ros, **{name: value})[0]
        assert not r.successful and "read-only" in r.reason
    r = _set(ros, num_agents=-3)[0]
    assert not r.successful and "num_agents" in r.reason


def test_a_flood_of_bad_goals_is_logged_a_few_times_with_a_count(ros):
    deep = QoSProfile(depth=1000)  # this side keeps every message; the node's queues are its own
    flood = ros.node.create_publisher(type(pose(0, 0)), "goal_pose", deep)
    answers = []
    ros.node.create_subscription(PlannerStatus, "plan_status", answers.append, deep)
    assert ros.spin_until(lambda: flood.get_subscription_count() > 0, 10)
    t0, k = time.monotonic(), 0
    while time.monotonic() - t0 < 6.5:  # ~200 a second for longer than the 5 s log period
        flood.publish(pose(float("nan"), float(k)))
        k += 1
        ros.spin_for(0.005)
    assert ros.spin_until(lambda: len(answers) >= 50, 30), len(answers)
    assert all(s.error_code == P.INVALID_INPUT for s in answers)  # each one that arrived
    ros.spin_for(0.5)
    ros.node_proc.stop()
    lines = [ln for ln in ros.node_proc.output.splitlines() if "goal_pose rejected" in ln]
    assert 2 <= len(lines) <= 3, lines  # the first at once, then one a period, with the count
    assert "more like it since the last line" in lines[1], lines


def _run_with_params(text, ends_itself):
    """
    Run the node on a parameter file holding ``text``; return (exit code, output).

    A bad file ends the node by itself (waited for up to 60 s: imports alone take seconds on a
    loaded machine); a good one runs until "ready", then gets a Ctrl-C.
    """
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        f.write(
            "planner_node:\n  ros__parameters:\n"
            + "".join(f"    {ln}\n" for ln in text.splitlines())
        )
    try:
        node = Background([node_executable(), "--ros-args", "--params-file", f.name])
        if ends_itself:
            try:
                node.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                pass
        else:
            node.wait_for("ready", 60)
        _, code, out = node.stop()
        return code, out
    finally:
        os.unlink(f.name)


def test_parameter_file_slips():
    code, out = _run_with_params("penalty: 50\nbounds: [-5, 5, -5, 5]\nrobot_radius: 1", False)
    assert "ready" in out and "Traceback" not in out, out  # ints for doubles: accepted
    code, out = _run_with_params("frame_id: odom", False)  # the old name is still read
    assert "parameter frame_id is now called global_frame" in out, out
    assert "ready: frame 'odom'" in out and "Traceback" not in out, out
    for text, words in (
        ("num_agents: -3", "num_agents=-3: must be in [0, 10000]"),
        ("penalty: fifty", "penalty='fifty': must be a number"),
        ("algorithm: ga", "algorithm='ga'"),
    ):
        code, out = _run_with_params(text, True)
        assert code == 1 and "Traceback" not in out, out
        lines = [ln for ln in out.splitlines() if ln.strip()]
        assert len(lines) == 1 and words in lines[0], out
