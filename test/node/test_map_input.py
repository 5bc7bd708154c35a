"""
Maps over DDS: a corridor, a wall that closes it, replanning, start from the robot pose.

Bad maps keep the last good one.
"""

import time

import numpy as np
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

from geometry_msgs.msg import PoseStamped  # noqa: E402
from mpa_planner_msgs.msg import ObstacleArray, PlannerStatus  # noqa: E402
from mpa_planner_msgs.srv import IsPathValid  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Path  # noqa: E402

RES = 0.1
MARGIN = 0.1


def grid_msg(grid, frame="map", res=RES, origin=(0.0, 0.0)):
    m = OccupancyGrid()
    m.header.frame_id = frame
    m.info.resolution = res
    m.info.height, m.info.width = grid.shape
    m.info.origin.position.x, m.info.origin.position.y = origin
    m.info.origin.orientation.w = 1.0
    m.data = grid.astype(np.int8).ravel().tolist()
    return m


def corridor_map(closed=False):
    g = np.zeros((100, 100), dtype=np.int16)
    g[48:52, :] = 100  # wall across y = 4.8 .. 5.2
    if not closed:
        g[48:52, 45:55] = 0  # gap x = 4.5 .. 5.5
    return g


@pytest.fixture(scope="module")
def ros():
    node = NodeProcess(
        {
            "scene": "",
            "use_robot_pose": True,
            "robot_pose_topic": "robot_pose",
            "robot_pose_type": "pose_stamped",
            "robot_radius": MARGIN,
            "max_map_cells": 20000,
        }
    )
    c = Client("mpa_maps_client")
    c.listen_to_planner()
    c.robot = c.node.create_publisher(PoseStamped, "robot_pose", 10)
    c.map = c.node.create_publisher(OccupancyGrid, "map", latched_qos())
    c.obs = c.node.create_publisher(ObstacleArray, "obstacles", latched_qos())
    c.valid = c.node.create_client(IsPathValid, "is_path_valid")
    assert c.spin_until(
        lambda: c.goal.get_subscription_count() > 0
        and c.robot.get_subscription_count() > 0
        and c.map.get_subscription_count() > 0
        and c.valid.service_is_ready(),
        20,
    ), node.output
    c.node_proc = node
    yield c
    c.close()
    node.stop()


def _wait_status(ros, n, timeout=20):
    assert ros.spin_until(lambda: len(ros.statuses) > n, timeout), ros.node_proc.output
    return ros.statuses[n]


def test_path_goes_through_the_corridor_from_the_robot_pose(ros):
    ros.map.publish(grid_msg(corridor_map()))
    for _ in range(8):  # a robot streams its pose; one volatile sample can precede the match
        ros.robot.publish(pose(2.0, 1.0))
        ros.spin_for(0.1)
    n, npath = len(ros.statuses), len(ros.paths)
    ros.goal.publish(pose(8.0, 9.0))
    st = _wait_status(ros, n)
    assert st.success, st.error_msg
    assert ros.spin_until(lambda: len(ros.paths) > npath, 5)
    pts = np.array([(p.pose.position.x, p.pose.position.y) for p in ros.paths[-1].poses])
    assert pts[0] == pytest.approx((2.0, 1.0)) and pts[-1] == pytest.approx((8.0, 9.0))
    cross = pts[np.argmin(np.abs(pts[:, 1] - 5.0))]
    assert 4.5 + MARGIN < cross[0] < 5.5 - MARGIN
    assert np.all((pts >= -1e-9) & (pts <= 10.0 + 1e-9))  # the map's extent is the bounds
    res = ros.wait_future(ros.valid.call_async(IsPathValid.Request(path=ros.paths[-1])))
    assert res.is_valid and res.min_clearance >= 0


def test_blocked_straight_path_is_invalid(ros):
    p = Path()
    p.header.frame_id = "map"
    p.poses = [pose(2.0, 1.0), pose(2.0, 9.0)]  # through the wall at x = 2
    res = ros.wait_future(ros.valid.call_async(IsPathValid.Request(path=p)))
    assert not res.is_valid and res.first_invalid_index == 0


def test_obstacle_dropped_onto_the_path_replans_at_once(ros):
    last = ros.paths[-1]
    st_prev = ros.statuses[-1]
    mid = last.poses[len(last.poses) * 3 // 4].pose.position
    npath = len(ros.paths)
    t0 = time.monotonic()
    ros.obs.publish(obstacle_array([(mid.x, mid.y, 0.4)]))
    assert ros.spin_until(lambda: len(ros.paths) > npath, 10)
    dt = time.monotonic() - t0
    assert dt < 3 * st_prev.planning_time + 1.0
    pts = [(p.pose.position.x, p.pose.position.y) for p in ros.paths[-1].poses]
    assert polyline_clearance(pts, [(mid.x, mid.y, 0.4)]) >= MARGIN - 1e-9
    assert pts[-1] == pytest.approx((8.0, 9.0))
    ros.obs.publish(obstacle_array([]))
    ros.spin_for(0.5)


def test_wall_that_closes_the_corridor(ros):
    n, npath = len(ros.statuses), len(ros.paths)
    ros.map.publish(grid_msg(corridor_map(closed=True)))  # the last path is blocked: replan
    st = _wait_status(ros, n)
    assert not st.success and st.error_code == PlannerStatus.NO_VALID_PATH, st.error_msg
    ros.spin_for(0.3)
    assert len(ros.paths) == npath  # nothing published for a failed plan


def test_bad_maps_keep_the_last_good_one(ros):
    for msg, code, words in [
        (grid_msg(np.zeros((200, 200))), PlannerStatus.INVALID_INPUT, "max_map_cells=20000"),
        (grid_msg(corridor_map(), frame="odom"), PlannerStatus.FRAME_MISMATCH, "odom"),
        (grid_msg(corridor_map(), res=0.0), PlannerStatus.INVALID_INPUT, "resolution"),
    ]:
        n = len(ros.statuses)
        ros.map.publish(msg)
        assert ros.spin_until(lambda: any(s.error_code == code for s in ros.statuses[n:]), 10)
        assert words in next(s for s in ros.statuses[n:] if s.error_code == code).error_msg
    # still the closed-corridor map: no path
    n = len(ros.statuses)
    ros.goal.publish(pose(8.0, 9.0))
    assert _wait_status(ros, n).error_code == PlannerStatus.NO_VALID_PATH
    # an open map again: planning works
    ros.map.publish(grid_msg(corridor_map()))
    ros.spin_for(0.5)
    n = len(ros.statuses)
    ros.goal.publish(pose(8.0, 9.0))
    assert ros.spin_until(lambda: any(s.success for s in ros.statuses[n:]), 20)


def test_a_partial_costmap_update_that_does_not_fit_is_refused_naming_the_field():
    msgs = pytest.importorskip("map_msgs.msg", reason="map_msgs is not installed "
                               "(make setup builds it from ../shared/ros-extras)")
    from mpa_planner.ros import conversions as conv
    from mpa_planner.app.costmap import Costmap
    from mpa_planner.app.status import Code, InputError

    base = Costmap(np.zeros((10, 20), np.int8), 0.1, (0.0, 0.0), threshold=100,
                   allow_unknown=True)

    def update(x, y, w, h, data, frame="map"):
        u = msgs.OccupancyGridUpdate()
        u.header.frame_id, u.x, u.y, u.width, u.height = frame, x, y, w, h
        u.data = list(data)
        return u

    ok = conv.costmap_with_update(update(18, 8, 2, 2, [100, 0, 0, 100]), base, "map")
    assert ok.values[8, 18] == 100 and ok.values[9, 19] == 100 and ok.values[8, 19] == 0
    for msg, costmap, words in (
        (update(19, 8, 2, 2, [0] * 4), base, "does not fit"),
        (update(0, 0, 2, 2, [0] * 3), base, "costmap_update.data: 3 values"),
        (update(0, 0, 1, 1, [101]), base, "costmap_update.data"),
        (update(0, 0, 1, 1, [0]), None, "no costmap yet"),
        (update(0, 0, 1, 1, [0], frame="odom"), base, "frame_id"),
    ):
        with pytest.raises(InputError) as e:
            conv.costmap_with_update(msg, costmap, "map")
        assert words in str(e.value)
        assert e.value.code in (Code.INVALID_INPUT, Code.FRAME_MISMATCH)
