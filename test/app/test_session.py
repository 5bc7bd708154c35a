"""The node's world model and policy without ROS (PlannerSession), and the log throttle."""

import numpy as np
import pytest

from mpa_planner.core import CircleObstacle, map_from_grid
from mpa_planner.app.parameters import PARAMETERS, Settings
from mpa_planner.app.session import PlannerSession
from mpa_planner.app.status import Code, InputError
from mpa_planner.app.throttle import RepeatThrottle


def settings(**kw):
    return Settings.from_values({**{n: s.default for n, s in PARAMETERS.items()}, **kw})


def test_no_start_then_a_request_from_the_given_start():
    s, ses = settings(), PlannerSession()
    with pytest.raises(InputError) as e:
        ses.request((1.0, 1.0, None), s)
    assert e.value.code == Code.NO_START
    ses.set_start((0.0, 0.0, 0.3), s)
    req = ses.request((5.0, 5.0, 1.0), s, source="topic")
    assert req.scene.start == (0.0, 0.0) and req.scene.goal == (5.0, 5.0) and req.goal_yaw == 1.0
    assert req.plan_kwargs["margin"] == 0.0


def test_a_bad_start_is_refused_and_the_last_good_one_stays():
    s, ses = settings(robot_radius=0.5), PlannerSession()
    ses.set_obstacles((CircleObstacle(2.0, 2.0, 1.0),))
    ses.set_start((0.0, 0.0, None), s)
    for bad, code in (
        ((2.0, 3.2, None), Code.START_OCCUPIED),
        ((20.0, 0.0, None), Code.START_OUTSIDE_BOUNDS),
    ):
        with pytest.raises(InputError) as e:
            ses.set_start(bad, s)
        assert e.value.code == code
    assert ses.start == (0.0, 0.0, None)


def test_robot_pose_is_the_start_only_while_none_was_given():
    s, ses = settings(use_robot_pose=True), PlannerSession()
    ses.set_robot_pose((1.0, 2.0, 0.0))
    assert ses.request((5.0, 5.0, None), s).scene.start == (1.0, 2.0)
    ses.set_start((-1.0, -1.0, None), s)
    assert ses.request((5.0, 5.0, None), s).scene.start == (-1.0, -1.0)


def test_check_path_is_exact_against_circles_and_cells():
    s, ses = settings(), PlannerSession()
    ses.set_obstacles((CircleObstacle(0.0, 0.0, 1.0),))
    c = ses.check_path(np.array([[-3.0, 2.0], [3.0, 2.0]]), margin=0.5)
    assert c.valid and c.clearance == pytest.approx(1.0 - 0.5)  # distance 2 - r 1 - margin
    c = ses.check_path(np.array([[-3.0, 3.0], [-3.0, 1.2], [3.0, 1.2]]), margin=0.5)
    assert not c.valid and c.first_invalid == 1 and c.clearance == pytest.approx(0.2 - 0.5)
    occ = np.zeros((10, 10), dtype=bool)
    occ[4:6, 4:6] = True  # squares [4, 6]^2, 1 m cells
    ses.set_obstacles(())
    ses.set_map(map_from_grid(np.where(occ, 100, 0), 1.0, (0.0, 0.0)))
    c = ses.check_path(np.array([[1.0, 7.0], [9.0, 7.0]]), margin=0.0)
    assert c.valid and c.clearance == pytest.approx(1.0)
    assert ses.bounds(s) == ((0.0, 10.0), (0.0, 10.0))  # the map's extent


def test_replan_only_when_the_last_path_is_blocked():
    s, ses = settings(), PlannerSession()
    ses.set_start((0.0, 0.0, None), s)
    req = ses.request((8.0, 0.0, None), s)

    class Done:
        path = np.array([[0.0, 0.0], [8.0, 0.0]])

    req.result = Done()
    for code, source in ((Code.NONE, "service"), (Code.NO_VALID_PATH, "topic")):
        req.code, req.source = code, source  # a query's path, a failure: not the robot's plan
        assert not ses.finished(req) and ses.last_goal is None
    req.code, req.source = Code.NONE, "topic"
    assert ses.finished(req)  # published: the robot's plan now
    ses.set_obstacles((CircleObstacle(4.0, 3.0, 1.0),))
    assert ses.replan_request(s) is None  # still clear
    ses.set_obstacles((CircleObstacle(4.0, 0.5, 1.0),))
    again = ses.replan_request(s)
    assert again is not None and again.source == "replan" and again.scene.goal == (8.0, 0.0)
    assert ses.replan_request(settings(replan_on_obstacles=False)) is None


def test_throttle_lets_the_first_through_then_one_per_period_with_the_count():
    now = [0.0]
    t = RepeatThrottle(period=5.0, clock=lambda: now[0])
    assert t("goal") == 0
    assert [t("goal") for _ in range(999)] == [None] * 999
    assert t("start") == 0  # keys are separate
    now[0] = 5.0
    assert t("goal") == 999 and t("goal") is None


def test_recent_messages_drop_a_second_delivery_only():
    from mpa_planner.app.throttle import RecentMessages
    seen = RecentMessages(size=2)
    assert seen.first("a") and not seen.first("a") and seen.first("b")
    assert not seen.first("a")  # still among the last 2
    assert seen.first("c") and seen.first("a")                                 # "a" was forgotten


def test_feedback_lengths_measure_with_the_plans_own_cost():
    from mpa_planner.core import PathCost, scenes
    from mpa_planner.app.session import FeedbackLengths
    s, ses = settings(scene="1a"), PlannerSession()
    ses.apply_scene("1a")
    req = ses.request((4.0, 6.0, None), s)
    lengths = FeedbackLengths(req)
    x = np.array([1.0, 1.0, 2.0, 3.0, 3.0, 4.5, 3.5, 5.5])
    assert np.isnan(lengths(x))                                                # no plan cost yet
    req.cost = PathCost(scenes.get("1a"), 4, 100)
    assert lengths(x) == pytest.approx(float(req.cost.terms(x[None, :]).length[0]))


def test_where_a_request_naming_no_start_begins():
    s, ses = settings(), PlannerSession()

    def tf_knows():
        return (7.0, 7.0, 0.0)

    def tf_does_not():
        raise InputError(Code.TF_ERROR, "no transform map -> base_link")

    assert ses.start_for(s) is None and ses.start_for(s, tf_does_not) is None  # nothing known
    assert ses.start_for(s, tf_knows) == (7.0, 7.0, 0.0)  # TF when nothing else is known
    with pytest.raises(InputError) as e:  # a Nav2 goal that means the robot: TF's word
        ses.start_for(s, tf_does_not, robot_first=True)
    assert e.value.code == Code.TF_ERROR
    with pytest.raises(InputError) as e:
        ses.start_for(s, robot_first=True)  # no TF and nothing received
    assert e.value.code == Code.TF_ERROR and "tf2_ros is not installed" in str(e.value)
    ses.set_start((1.0, 2.0, None), s)
    assert ses.start_for(s, tf_knows) == (1.0, 2.0, None)  # the given start comes first
    assert ses.start_for(s, robot_first=True) == (1.0, 2.0, None)  # without TF
    assert ses.start_for(s, tf_knows, robot_first=True) == (7.0, 7.0, 0.0)  # with TF: the robot


def test_a_bad_goal_is_named_as_the_goal_not_the_start():
    s, ses = settings(robot_radius=0.5), PlannerSession()
    ses.set_obstacles((CircleObstacle(2.0, 2.0, 1.0),))
    ses.set_start((0.0, 0.0, None), s)
    for goal, code, words in (
        ((2.0, 3.2, None), Code.GOAL_OCCUPIED, "goal=(2.0, 3.2)"),
        ((20.0, 0.0, None), Code.GOAL_OUTSIDE_BOUNDS, "goal=(20.0, 0.0)"),
    ):
        with pytest.raises(InputError) as e:
            ses.request(goal, s)
        assert e.value.code == code and words in str(e.value) and "start" not in str(e.value)
    with pytest.raises(InputError) as e:  # a via pose: named by its place among the goals
        ses.request((5.0, 5.0, None), s, vias=[(20.0, 0.0, None)])
    assert e.value.code == Code.GOAL_OUTSIDE_BOUNDS and "goals[0]" in str(e.value)
