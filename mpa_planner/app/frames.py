"""
Rigid transforms of poses, ROS-free (what tf2_geometry_msgs does for a PoseStamped, in numpy).

A transform is ``(translation (3,), rotation quaternion (x, y, z, w))`` as in
``geometry_msgs/TransformStamped``: it maps coordinates in the child frame to the parent frame.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["quaternion_multiply", "rotate", "transform_pose", "yaw_of"]


def quaternion_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions ``(x, y, z, w)``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def rotate(q, v) -> np.ndarray:
    """Vector ``v`` (3,) rotated by the unit quaternion ``q`` ``(x, y, z, w)``."""
    q = np.asarray(q, float)
    u, w = q[:3], q[3]
    v = np.asarray(v, float)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def transform_pose(translation, rotation, position, orientation):
    """
    Return ``(position (3,), orientation (4,))`` of a pose given in the child frame.

    ``translation``, ``rotation``: the child frame in the parent frame; ``position``,
    ``orientation``: the pose in the child frame. An all-zero ``orientation`` (none given) stays
    all-zero.
    """
    rot = np.asarray(rotation, float)
    norm = float(np.linalg.norm(rot))
    if not math.isfinite(norm) or norm == 0.0:
        raise ValueError(f"rotation={list(rotation)}: not a quaternion")
    rot = rot / norm
    p = rotate(rot, position) + np.asarray(translation, float)
    o = np.asarray(orientation, float)
    if not np.any(o):
        return p, o
    return p, quaternion_multiply(rot, o)


def yaw_of(q) -> float | None:
    """Yaw (rad) of a quaternion ``(x, y, z, w)``; None for the all-zero one (no orientation)."""
    x, y, z, w = (float(v) for v in q)
    if x == y == z == w == 0.0:
        return None
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
