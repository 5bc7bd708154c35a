"""Pose transforms (what tf2_geometry_msgs does for a PoseStamped) against closed-form cases."""

import math

import numpy as np
import pytest

from mpa_planner.app.frames import quaternion_multiply, rotate, transform_pose, yaw_of


def quat(yaw, axis=(0.0, 0.0, 1.0)):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([*(a * math.sin(yaw / 2)), math.cos(yaw / 2)])


def test_a_planar_transform_rotates_then_translates():
    # odom in map: 90 degrees left, at (2, 1); a pose (1, 0) facing 0 in odom is (2, 2) facing 90
    p, q = transform_pose((2.0, 1.0, 0.0), quat(math.pi / 2), (1.0, 0.0, 0.0), quat(0.0))
    assert np.allclose(p, (2.0, 2.0, 0.0))
    assert yaw_of(q) == pytest.approx(math.pi / 2)


def test_yaws_add_and_a_missing_orientation_stays_missing():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = rng.uniform(-math.pi, math.pi, 2)
        t = rng.normal(size=3)
        p, q = transform_pose(t, quat(a), (0.0, 0.0, 0.0), quat(b))
        assert np.allclose(p, t)
        assert math.remainder(yaw_of(q) - (a + b), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    p, q = transform_pose((1, 2, 3), quat(0.4), (1, 0, 0), (0, 0, 0, 0))
    assert yaw_of(q) is None and np.allclose(p, (1 + math.cos(0.4), 2 + math.sin(0.4), 3))


def test_rotation_matches_the_rotation_matrix_and_products_compose():
    rng = np.random.default_rng(1)
    for _ in range(20):
        axis, ang, v = rng.normal(size=3), rng.uniform(-3, 3), rng.normal(size=3)
        q = quat(ang, axis)
        k = axis / np.linalg.norm(axis)
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K  # Rodrigues
        assert np.allclose(rotate(q, v), R @ v)
        q2 = quat(rng.uniform(-3, 3), rng.normal(size=3))
        assert np.allclose(rotate(quaternion_multiply(q, q2), v), rotate(q, rotate(q2, v)))


def test_an_unnormalised_rotation_is_normalised_and_a_zero_one_refused():
    p, _ = transform_pose((0, 0, 0), 3.0 * quat(math.pi), (1.0, 0.0, 0.0), quat(0.0))
    assert np.allclose(p, (-1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="rotation"):
        transform_pose((0, 0, 0), (0, 0, 0, 0), (1, 0, 0), (0, 0, 0, 1))
