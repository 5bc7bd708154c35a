"""The route's line-of-sight shortcut against the map's own cells and a dense cost integral."""

import numpy as np
import pytest

from mpa_planner.core.costfield import CostField
from mpa_planner.core.grid import scene_from_grid
from mpa_planner.core.route import SegmentChecker, find_route
from mpa_planner.core.route_polish import shortcut

import block_maps  # test/core's helpers
from block_maps import random_blocks as _scene
from occupied_cells import cell_clearance

RES, MARGIN = block_maps.RES, 0.15


def _chain(scene):
    """Return the route's chain of cell centres (start and goal at its ends), repeats dropped."""
    chain = find_route(scene, MARGIN).chain
    keep = np.r_[True, np.any(np.diff(chain, axis=0) != 0, axis=1)]
    return chain[keep]


def _dense_cost(costs, weight, a, b, samples=2000):
    """``integral of (1 + w f) ds`` along ``a``-``b`` by the midpoint rule, ``samples`` pieces."""
    t = (np.arange(samples) + 0.5) / samples
    x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
    return float(np.hypot(*(b - a)) * np.mean(1.0 + weight * costs.at(x, y)))


def _kept_indices(chain, out):
    """Return the indices in ``chain`` of the points of ``out`` (a subsequence of it)."""
    idx, k = [], 0
    for p in out:
        while not np.array_equal(chain[k], p):
            k += 1
        idx.append(k)
    return np.array(idx)


@pytest.mark.parametrize("seed", range(4))
def test_shortcut_keeps_the_margin_and_each_jump_is_as_far_as_it_sees(seed):
    """
    Keep the margin by the map's cells, and let no kept jump go one point further.

    The shortcut keeps the chain's ends and some of its points, in order; every segment keeps
    the margin from the map's occupied squares (brute force over the cells); and no kept jump
    could have gone one point further (that jump comes closer than the margin).
    """
    scene = _scene(seed)
    chain = _chain(scene)
    checker = SegmentChecker(scene.obstacle_array, scene.square_array, scene.grid)
    out = shortcut(chain, checker, MARGIN, resolution=RES)
    idx = _kept_indices(chain, out)
    assert idx[0] == 0 and idx[-1] == len(chain) - 1 and np.all(np.diff(idx) > 0)
    assert len(out) < len(chain) / 3
    assert cell_clearance(out, scene.grid) >= MARGIN - 1e-9
    for a, b in zip(idx[:-1], idx[1:]):
        if b < len(chain) - 1:
            further = chain[[a, b + 1]]
            assert cell_clearance(further, scene.grid) < MARGIN


@pytest.mark.parametrize("seed", range(2))
def test_a_cost_aware_shortcut_is_no_dearer_than_the_steps_it_replaces(seed):
    """
    Take a jump with costs only where it is no dearer than the steps it replaces.

    Every jump kept costs (a dense integral of ``1 + w f``) no more than the chain's steps it
    replaces (within the half-cell sampling's error), and still keeps the margin.
    """
    scene = _scene(seed)
    costs = CostField.from_distance(scene, 0.1, 0.6, 3.0)
    weight = 3.0
    chain = _chain(scene)
    checker = SegmentChecker(scene.obstacle_array, scene.square_array, scene.grid)
    out = shortcut(chain, checker, MARGIN, costs, weight, RES)
    plain = shortcut(chain, checker, MARGIN, resolution=RES)
    idx = _kept_indices(chain, out)
    assert idx[0] == 0 and idx[-1] == len(chain) - 1 and np.all(np.diff(idx) > 0)
    assert cell_clearance(out, scene.grid) >= MARGIN - 1e-9
    for a, b in zip(idx[:-1], idx[1:]):
        steps = sum(_dense_cost(costs, weight, chain[k], chain[k + 1]) for k in range(a, b))
        assert _dense_cost(costs, weight, chain[a], chain[b]) <= steps * 1.01
    dense = sum(_dense_cost(costs, weight, p, q) for p, q in zip(out[:-1], out[1:]))
    dense_plain = sum(_dense_cost(costs, weight, p, q) for p, q in zip(plain[:-1], plain[1:]))
    assert dense <= dense_plain * 1.01  # the cost-aware one is no dearer than the shortest


@pytest.mark.parametrize("corridor, cost_weight", [(1, 0.0), (2, 0.0), (2, 2.0)])
def test_the_short_jumps_judged_in_chunks_change_nothing(monkeypatch, corridor, cost_weight):
    """
    The walk's short jumps judged a chunk of points at once give the same route, point for point.

    On mazes (1- and 2-cell corridors: most jumps of 2-8 points, so the chunks are used), with
    and without costs, against the same walk asking the checker jump by jump (SHORT_JUMPS 1:
    no chunk); and each chunk's verdicts are those the checker gives one start at a time.
    """
    import mpa_planner.core.route_polish as rp
    from mpa_planner.core.synthetic_maps import maze

    occ, res = maze(seed=3, rows=12, cols=14, corridor=corridor)
    scene = scene_from_grid(occ, res, start=(1.5, 1.5),
                            goal=(occ.shape[1] - 1.5, occ.shape[0] - 1.5))
    margin = 0.25
    costs = CostField.from_distance(scene, 0.3, 2.0, 1.0) if cost_weight else None
    chain = find_route(scene, margin).chain
    checker = SegmentChecker(scene.obstacle_array, scene.square_array, scene.grid)
    calls = []
    fill = rp._ShortJumps._fill
    monkeypatch.setattr(rp._ShortJumps, "_fill", lambda self, i: calls.append(i) or fill(self, i))
    chunked = shortcut(chain, checker, margin, costs, cost_weight, 1.0)
    assert len(calls) >= 3  # the chunks were used
    monkeypatch.setattr(rp, "SHORT_JUMPS", 1)
    single = shortcut(chain, checker, margin, costs, cost_weight, 1.0)
    np.testing.assert_array_equal(chunked, single)
    assert len(chunked) < len(chain)
    # one start a segment, as one start at a time
    i = np.arange(len(chain) - 5)
    ks = 2 + i % 4
    many = checker.lattice_verdicts(chain[i], chain[i + ks], margin)
    one = [checker.lattice_verdicts(chain[a], chain[a + k][None, :], margin)[0]
           for a, k in zip(i, ks)]
    np.testing.assert_array_equal(many, one)
    assert {0, 1} <= set(many.tolist())
