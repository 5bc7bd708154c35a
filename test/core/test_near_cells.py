"""The nearest occupied cell of a point: its distance and its offset, against closed forms."""

import numpy as np

from mpa_planner.core.grid import near_cell_distance, near_cell_offset


def _brute(occ, u, v):
    """Return the offset ``(du, dv)`` to the nearest point of any occupied cell, by all cells."""
    rows, cols = np.nonzero(occ)
    du = u[:, None] - np.clip(u[:, None], cols, cols + 1)
    dv = v[:, None] - np.clip(v[:, None], rows, rows + 1)
    k = np.argmin(du * du + dv * dv, axis=1)
    p = np.arange(len(u))
    return du[p, k], dv[p, k]


def test_the_offset_of_a_point_from_one_cell_is_the_point_less_its_clamp():
    occ = np.zeros((9, 9), bool)
    occ[4, 4] = True  # the square [4, 5] x [4, 5]
    u = np.array([2.5, 4.5, 6.0, 5.5, 4.2, 3.0])
    v = np.array([4.5, 2.5, 6.0, 3.0, 4.7, 3.0])
    du, dv = near_cell_offset(occ, u, v, 2)
    np.testing.assert_allclose(du, [-1.5, 0.0, 1.0, 0.5, 0.0, -1.0])
    np.testing.assert_allclose(dv, [0.0, -1.5, 1.0, -1.0, 0.0, -1.0])  # inside: 0
    # farther than the reach: none near, 0
    du, dv = near_cell_offset(occ, np.array([0.2]), np.array([0.2]), 2)
    assert du[0] == 0.0 and dv[0] == 0.0


def test_the_offset_is_to_the_nearest_cell_and_its_length_the_distance():
    rng = np.random.default_rng(7)
    occ = rng.random((30, 40)) < 0.3
    u, v = rng.uniform(-1.0, 41.0, 3000), rng.uniform(-1.0, 31.0, 3000)
    reach = 2
    du, dv = near_cell_offset(occ, u, v, reach)
    d = near_cell_distance(occ, u, v, reach)
    bu, bv = _brute(occ, u, v)
    near = np.hypot(bu, bv) <= reach
    assert near.sum() > 2000
    np.testing.assert_allclose(np.hypot(du, dv)[near], np.hypot(bu, bv)[near], atol=1e-12)
    np.testing.assert_allclose(np.hypot(du, dv)[near], d[near], atol=1e-12)
    # where the nearest cell is unique, the offset is that cell's (ties may pick either)
    unique = near & (np.hypot(bu, bv) > 0)
    same = np.isclose(du, bu) & np.isclose(dv, bv)
    assert same[unique].mean() > 0.99
