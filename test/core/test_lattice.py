"""
The clearance lattice: capped, and updated locally when a map follows another (a costmap's cycle).

Checked against independent facts: a brute-force distance to the occupied squares, and a lattice
built whole from the new cells.
"""

import numpy as np
import pytest

from mpa_planner.core.grid import OccupancyMap, lattice_node_bounds


#: float64 noise of the brute-force distances (m)
EPS = 1e-12


def _random_map(shape=(120, 160), fill=0.02, seed=0):
    rng = np.random.default_rng(seed)
    occ = rng.random(shape) < fill
    occ[40:80, 70] = True  # a wall, so that distances vary
    return occ


def _brute_force(occ, res, points):
    """Exact distance from points (P, 2) (cell units from the origin) to the occupied squares."""
    rows, cols = np.nonzero(occ)
    dx = np.maximum(np.maximum(cols[None, :] - points[:, :1], points[:, :1] - cols - 1), 0.0)
    dy = np.maximum(np.maximum(rows[None, :] - points[:, 1:], points[:, 1:] - rows - 1), 0.0)
    return res * np.hypot(dx, dy).min(axis=1)


def test_the_lattice_is_exact_up_to_its_cap_and_at_least_the_cap_beyond():
    occ = np.zeros((60, 90), dtype=bool)
    occ[10:12, 5:8] = True  # one small block: most of the map is farther than the cap
    g = OccupancyMap(occ, 0.05, (0.0, 0.0))
    assert g.lattice_cap == pytest.approx(2.0)
    lat = g.clearance_lattice()
    a, b = np.mgrid[0:lat.shape[0]:7, 0:lat.shape[1]:5]
    pts = np.column_stack([b.ravel() / 2.0, a.ravel() / 2.0])  # lattice points in cells
    truth = _brute_force(occ, 0.05, pts)
    got = lat[a.ravel(), b.ravel()]
    near = truth < g.lattice_cap
    assert near.any() and (~near).any()
    np.testing.assert_allclose(got[near], truth[near], rtol=1e-6, atol=1e-7)
    assert np.all(got[~near] == np.float32(g.lattice_cap))
    # bounds: beyond the cap the upper bound says nothing (inf), the lower bound stays true
    xy = pts * 0.05
    lo, hi = g.clearance_bounds(xy)
    assert np.all(lo <= truth + 1e-9) and np.all(hi[near] >= truth[near] - 1e-9)
    assert np.all(np.isinf(hi[~near]))


def test_a_reach_beyond_the_cap_lifts_it():
    occ = np.zeros((60, 90), dtype=bool)
    occ[10:12, 5:8] = True
    g = OccupancyMap(occ, 0.05, (0.0, 0.0))
    g.clearance_lattice()
    g.require_reach(3.5)
    assert g.lattice_cap == np.inf
    far = g.clearance_lattice()[-1, -1]
    truth = _brute_force(occ, 0.05, np.array([[90.0, 60.0]]))[0]
    assert far == pytest.approx(truth, rel=1e-6) and far > 3.5


@pytest.mark.parametrize("change", ["added", "removed", "moved"])
def test_a_map_after_another_updates_its_lattice_locally_and_exactly(change):
    occ = _random_map((600, 900), fill=0.01)  # 5 cm cells: 30 m x 45 m
    occ[300:306, 290:296] = True  # a 0.3 m box
    before = OccupancyMap(occ, 0.05, (-3.0, 2.0))
    before.clearance_lattice()
    new = occ.copy()
    if change == "added":
        new[100:106, 600:606] = True
    elif change == "moved":  # by 0.2 m, as a costmap's obstacle moves in a cycle
        new[300:306, 290:296] = False
        new[300:306, 294:300] = True
    else:  # the wall taken away: a change over 2 m long
        new[40:80, 70] = False
    after = OccupancyMap(new, 0.05, (-3.0, 2.0), previous=before)
    whole = OccupancyMap(new, 0.05, (-3.0, 2.0))
    np.testing.assert_array_equal(after.clearance_lattice(), whole.clearance_lattice())
    assert whole.lattice_points_built == whole.clearance_lattice().size
    # a small change costs a small part of a whole build
    assert after.lattice_points_built <= 0.1 * whole.lattice_points_built


def test_an_unchanged_map_shares_the_lattice_and_another_frame_builds_it_whole():
    occ = _random_map()
    before = OccupancyMap(occ, 0.05, (0.0, 0.0))
    lat = before.clearance_lattice()
    same = OccupancyMap(occ.copy(), 0.05, (0.0, 0.0), previous=before)
    assert same.clearance_lattice() is lat and same.lattice_points_built == 0
    moved = OccupancyMap(occ.copy(), 0.05, (0.05, 0.0), previous=before)  # another origin
    moved.clearance_lattice()
    assert moved.lattice_points_built == lat.size


@pytest.mark.parametrize("res, margins, fill, spread", [
    (0.05, (0.0, 0.05, 0.12), 0.03, 1.5),  # reaches of 3+ cells: lattice, then the k-d tree
    (1.0, (0.25, 0.5, 0.9), 0.25, 6.0),  # 1-2 cells: open segments judged by the cells
])
def test_the_batched_segment_verdicts_never_contradict_the_exact_clearance(res, margins, fill,
                                                                           spread):
    """Shortcut tests judged in batches: 1 only if clear, 0 only if not (#17); clearance too."""
    from mpa_planner.core.route import SegmentChecker

    occ = _random_map(fill=fill, seed=4)
    g = OccupancyMap(occ, res, (0.0, 0.0))
    checker = SegmentChecker(np.zeros((0, 3)), g.exposed_squares(), g)
    rng = np.random.default_rng(5)
    seen = set()
    for _ in range(20):
        p = rng.uniform((0.0, 0.0), (160 * res, 120 * res))
        qs = p + rng.normal(0.0, spread * res / 0.05 if res < 1 else spread, (5, 2))
        qs = np.clip(qs, 0.0, (160 * res - 1e-6, 120 * res - 1e-6))
        for m in margins:
            verdicts = checker.lattice_verdicts(p, qs, m)
            for q, v in zip(qs, verdicts):
                t = np.linspace(0.0, 1.0, 400)[:, None]
                dense = (p + t * (q - p)) / res  # cells; 400 samples: within 1e-2 cell of exact
                exact = _brute_force(occ, res, dense).min()
                spacing = np.hypot(*(q - p)) / 399
                if v == 1:
                    assert exact >= m - 1e-9, (p, q, m, exact)
                elif v == 0:
                    assert exact - spacing / 2 < m, (p, q, m, exact)
                seen.add(int(v))
                c = checker.clearance(p, q, m)  # below m exactly when the segment comes closer
                if c < m:
                    assert exact - spacing / 2 < m, (p, q, m, exact, c)
                else:
                    assert exact >= m - 1e-9
    assert seen == {-1, 0, 1} if res < 1 else {0, 1} <= seen


def test_lattice_bounds_bracket_the_exact_distance_to_float64_rounding():
    # guarantees "V == 0 proves clear": the objective's and the map's bounds (one function) hold
    # the exact distance at lattice points and anywhere, float32 rounding included (a resolution
    # that no float32 holds exactly); EPS is float64 noise, far below the float32 lattice's
    occ = _random_map(shape=(70, 90), fill=0.03, seed=3)
    res = 0.07
    g = OccupancyMap(occ, res, (0.0, 0.0))
    lat, step = g.clearance_lattice(), 0.5 * res
    rng = np.random.default_rng(1)
    a, b = np.mgrid[0:lat.shape[0], 0:lat.shape[1]]
    nodes = np.column_stack([b.ravel() / 2.0, a.ravel() / 2.0])
    anywhere = rng.uniform((0.0, 0.0), (90.0, 70.0), (4000, 2))
    for pts in (nodes, anywhere):
        truth = _brute_force(occ, res, pts)
        lo, hi = g.clearance_bounds(pts * res)
        assert np.all(lo <= truth + EPS) and np.all(truth <= hi + EPS)
        # from each of the 4 nodes around a point, as the objective bounds a straddling sample
        u, v = pts[:, 0] * 2.0, pts[:, 1] * 2.0
        j0 = np.clip(np.floor(u), 0, lat.shape[1] - 2).astype(int)
        i0 = np.clip(np.floor(v), 0, lat.shape[0] - 2).astype(int)
        for di in (0, 1):
            for dj in (0, 1):
                r = step * np.hypot(u - (j0 + dj), v - (i0 + di))
                lo, hi = lattice_node_bounds(lat[i0 + di, j0 + dj], r, g.lattice_cap)
                assert np.all(lo <= truth + EPS) and np.all(truth <= hi + EPS)
    # the float32 lattice alone, without its allowance, overstates the distance at some nodes
    truth = _brute_force(occ, res, nodes)
    assert np.any(lat[a.ravel(), b.ravel()].astype(np.float64) > truth + 100 * EPS)


def test_a_segment_that_dips_between_its_points_is_not_judged_clear():
    # a segment passes a cell's corner 0.24 away, the corner's foot midway between two of its
    # points a quarter cell apart (each 0.2717 from the corner): at margin 0.25 it is not clear
    # (closed form), though every point keeps the margin
    from mpa_planner.core.route import SegmentChecker

    occ = np.zeros((10, 10), bool)
    occ[5, 5] = True  # the square [5, 6] x [5, 6]
    g = OccupancyMap(occ, 1.0, (0.0, 0.0))
    checker = SegmentChecker(np.zeros((0, 3)), g.exposed_squares(), g)
    u = np.array([1.0, -1.0]) / np.sqrt(2.0)
    foot = np.array([6.0, 6.0]) + 0.24 * np.array([1.0, 1.0]) / np.sqrt(2.0)
    p, q = foot - 0.875 * u, foot + 0.875 * u  # 1.75 long: 8 points, the foot between two
    assert checker.lattice_verdicts(p, q[None, :], 0.25)[0] != 1
    assert checker.clearance(p, q, 0.25) < 0.25
    assert checker.lattice_verdicts(p, q[None, :], 0.2)[0] == 1  # 0.24 keeps 0.2
