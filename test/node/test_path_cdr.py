"""
The plan topic's CDR bytes and the fast poses: rclpy's own serializer is the reference.

``path_cdr`` writes a ``nav_msgs/Path`` as serialized bytes (the topic is published raw);
``path_to_msg`` builds its poses without their constructors. Both must give exactly the message
that rclpy's field-by-field conversion gives, for every alignment a frame name can cause.
"""

import numpy as np
import pytest
from ros_harness import require_ros

require_ros()

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from mpa_planner.ros import conversions as conv  # noqa: E402
from mpa_planner.ros.path_cdr import path_cdr  # noqa: E402


def _by_constructors(points, frame, stamp, goal_yaw) -> Path:
    """Build the path as rclpy's documented API does, field by field (the reference)."""
    xy, qz, qw = conv.path_poses(points, goal_yaw)
    path = Path()
    path.header.frame_id, path.header.stamp = frame, stamp
    for (x, y), z, w in zip(xy, qz, qw):
        ps = PoseStamped()
        ps.header.frame_id, ps.header.stamp = frame, stamp
        ps.pose.position.x, ps.pose.position.y = float(x), float(y)
        ps.pose.orientation.z, ps.pose.orientation.w = float(z), float(w)
        path.poses.append(ps)
    return path


@pytest.mark.parametrize("count", [0, 1, 2, 7, 1200])
@pytest.mark.parametrize("frame", ["", "m", "map", "odom", "mapxyz", "a_long_frame_name", "ü"])
def test_path_bytes_and_poses_are_rclpys_own(count, frame):
    rng = np.random.default_rng(count)
    pts = rng.normal(0.0, 20.0, (count, 2))
    stamp = Time(sec=-3 if count == 7 else 1_700_000_123, nanosec=999_999_999)
    ref = _by_constructors(pts, frame, stamp, 0.7)
    assert conv.path_to_msg(pts, frame, stamp, 0.7) == ref
    raw = path_cdr(*conv.path_poses(pts, 0.7), frame, stamp.sec, stamp.nanosec)
    back = deserialize_message(raw, Path)
    assert back == ref
    assert len(raw) == len(serialize_message(ref))  # no trailing bytes, no missing padding
    if count:
        assert back.poses[-1].pose.orientation.z == pytest.approx(np.sin(0.35))
        assert back.poses[0].header.frame_id == frame


def test_fast_poses_are_used_where_the_slots_are_rosidls():
    # (the constructors' fallback would be 6x slower for long paths: say so if it is taken)
    assert conv._SLOTS_AS_GENERATED
