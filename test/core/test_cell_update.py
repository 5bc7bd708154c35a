"""Route structures patched where a few cells changed equal those built whole (cell_update)."""

import numpy as np
import pytest
from scipy import ndimage

from mpa_planner.core import Scene, map_from_grid
from mpa_planner.core.cell_update import block_arrays, changed_box, patch_block_arrays, relabel
from mpa_planner.core.costfield import CostField
from mpa_planner.core.grid import OccupancyMap
from mpa_planner.core.route import _FreeCells, _GridGraph, find_route, prepare_routes


def _same_partition(a, b):
    """Whether labels ``a`` and ``b`` are the same components, numbered alike or not."""
    if not np.array_equal(a > 0, b > 0):
        return False
    pairs = np.unique(np.stack([a[a > 0], b[b > 0]]), axis=1)
    return len(np.unique(pairs[0])) == pairs.shape[1] == len(np.unique(pairs[1]))


def _changed(rng, grid, fill):
    """Return ``grid`` with a random box of up to 5 x 5 cells set to random ``fill()`` values."""
    out = grid.copy()
    h, w = grid.shape
    bh, bw = rng.integers(1, 6, 2)
    r, c = rng.integers(0, h), rng.integers(0, w)
    part = out[r:r + bh, c:c + bw]
    part[...] = fill(part.shape)
    return out


def test_relabel_matches_a_whole_labelling_or_declines():
    rng = np.random.default_rng(1)
    patched = declined = 0
    for _ in range(1500):
        h, w = rng.integers(5, 40, 2)
        before = rng.random((h, w)) > rng.uniform(0.1, 0.6)
        labels = ndimage.label(before)[0]
        sizes = np.bincount(labels.ravel())
        after = _changed(rng, before, lambda s: rng.random(s) > 0.5)
        box = changed_box(after, before, grow=1)
        if box is None:
            continue
        got = relabel(labels, sizes, after, box)
        if got is None:
            declined += 1
            continue
        patched += 1
        new_labels, new_sizes = got
        assert _same_partition(new_labels, ndimage.label(after)[0])
        assert np.array_equal(np.bincount(new_labels.ravel(), minlength=len(new_sizes)),
                              new_sizes)
        outside = np.ones((h, w), bool)
        outside[box[0]:box[1], box[2]:box[3]] = False
        assert np.array_equal(new_labels[outside], labels[outside])  # labels kept
    assert patched > 300 and declined > 300  # both ways were taken


def test_relabel_declines_a_split_and_a_join():
    corridor = np.zeros((5, 9), bool)
    corridor[2, :] = True
    labels = ndimage.label(corridor)[0]
    cut = corridor.copy()
    cut[2, 4] = False  # the one corridor in two
    assert relabel(labels, np.bincount(labels.ravel()), cut, changed_box(cut, corridor, 1)) \
        is None
    two = cut
    labels = ndimage.label(two)[0]
    assert relabel(labels, np.bincount(labels.ravel()), corridor,
                   changed_box(corridor, two, 1)) is None


def test_block_patch_matches_a_whole_build():
    rng = np.random.default_rng(2)
    for _ in range(400):
        h, w = rng.integers(6, 50, 2)
        f = int(rng.integers(2, 6))
        before = rng.random((h, w)) > 0.3
        after = _changed(rng, before, lambda s: rng.random(s) > 0.5)
        cost0 = 1.0 + rng.random((h, w))
        cost1 = _changed(rng, cost0, lambda s: 1.0 + rng.random(s))
        boxes = [b for b in (changed_box(after, before), changed_box(cost1, cost0)) if b]
        if not boxes:
            continue
        box = (min(b[0] for b in boxes), max(b[1] for b in boxes),
               min(b[2] for b in boxes), max(b[3] for b in boxes))
        got, (b0, b1, a0, a1) = patch_block_arrays(block_arrays(before, f, cost0), after, f,
                                                   box, cost1)
        for x, y in zip(got, block_arrays(after, f, cost1)):
            assert x.shape == y.shape and np.array_equal(x, y)
        assert b0 <= box[0] // f and b1 * f >= box[1] and a0 <= box[2] // f and a1 * f >= box[3]


@pytest.mark.parametrize("with_cost", [False, True])
def test_graph_follow_matches_a_whole_build(with_cost):
    rng = np.random.default_rng(3)
    taken = 0
    for _ in range(300):
        h, w = rng.integers(6, 40, 2)
        before = rng.random((h, w)) > 0.25
        before[0, 0] = before[-1, -1] = True  # (the same box around the cells)
        after = _changed(rng, before, lambda s: rng.random(s) > 0.4)
        after[0, 0] = after[-1, -1] = True
        cost0 = 1.0 + rng.random((h, w)) if with_cost else None
        cost1 = _changed(rng, cost0, lambda s: 1.0 + rng.random(s)) if with_cost else None
        boxes = [changed_box(after, before)] + ([changed_box(cost1, cost0)] if with_cost else [])
        boxes = [b for b in boxes if b]
        if not boxes:
            continue
        region = (min(b[0] for b in boxes), max(b[1] for b in boxes),
                  min(b[2] for b in boxes), max(b[3] for b in boxes))
        old = _GridGraph(before, 0.1, cell_cost=cost0)
        old.cells_graph()
        new = _GridGraph(after, 0.1, cell_cost=cost1)
        new.follow(old, region)
        assert new._cells_csr is not None
        taken += 1
        whole = new._csr()
        got = new.cells_graph()
        assert np.array_equal(got.indptr, whole.indptr)
        assert np.array_equal(got.indices, whole.indices)
        assert np.array_equal(got.data, whole.data)
    assert taken > 200


def _room_map(holes=()):
    """Return a 420 x 420-cell room (over route.COARSE_ABOVE_CELLS) with a few pillars."""
    occ = np.zeros((420, 420), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for r, c in [(100, 100), (100, 300), (300, 100), (300, 300), (210, 210)]:
        occ[r - 20:r + 20, c - 20:c + 20] = True
    for r, c in holes:
        occ[r:r + 6, c:c + 6] = True
    return occ


@pytest.mark.parametrize("with_cost", [False, True])
def test_a_map_after_another_keeps_what_a_new_map_builds(with_cost):
    """A moving box: structures patched from the map before equal a new map's; so do routes."""
    res, margin, weight = 0.05, 0.22, 1.2
    first = OccupancyMap(_room_map(), res)
    first.clearance_lattice()

    def costs_of(grid):
        return CostField.from_distance(Scene((1, 1), (2, 2), (), grid.bounds, grid=grid), margin)

    before_costs = costs_of(first) if with_cost else None
    prepare_routes(first, margin, before_costs, weight if with_cost else 0.0)
    prev = first
    for k, hole in enumerate([(60, 200), (61, 201), (150, 380), (400, 30)]):
        occ = _room_map([hole])
        after = OccupancyMap(occ, res, previous=prev)
        after.clearance_lattice()
        fresh = OccupancyMap(occ, res)
        fresh.clearance_lattice()
        costs = costs_of(after) if with_cost else None
        for g in (after, fresh):
            prepare_routes(g, margin, costs, weight if with_cost else 0.0)
        (m_a, free_a), = after.kept_margins().items()
        (m_f, free_f), = fresh.kept_margins().items()
        assert m_a == m_f and isinstance(free_a, _FreeCells)
        assert _same_partition(free_a.labels, free_f.labels)
        blocks_a = (free_a._cost_blocks if with_cost else free_a._blocks).values()
        blocks_f = (free_f._cost_blocks if with_cost else free_f._blocks).values()
        for ba, bf in zip(blocks_a, blocks_f):
            ba, bf = (ba[2], bf[2]) if with_cost else (ba, bf)
            for x, y in zip(ba.arrays, bf.arrays):
                assert np.array_equal(x, y)
            ga, gf = ba.graph.cells_graph(), bf.graph.cells_graph()
            assert np.array_equal(ga.indptr, gf.indptr)
            assert np.array_equal(ga.indices, gf.indices)
            assert np.array_equal(ga.data, gf.data)
        assert free_a._prior is None  # (the map before is let go once built)
        for s, g in [((1.0, 1.0), (19.5, 19.0)), ((3.0, 18.0), (18.0, 2.5))]:
            ra = find_route(Scene(s, g, (), after.bounds, grid=after, costs=costs), margin,
                            weight if with_cost else 0.0)
            rf = find_route(Scene(s, g, (), fresh.bounds, grid=fresh, costs=costs), margin,
                            weight if with_cost else 0.0)
            assert ra.found and np.array_equal(ra.path, rf.path)
        prev = after


def test_a_plan_on_a_map_after_another_is_the_plan_on_a_new_map():
    from mpa_planner.core import plan

    occ = _room_map()
    first = map_from_grid(np.where(occ, 100, 0).astype(np.int8), 0.05, (0.0, 0.0))
    sc = Scene((1.0, 1.0), (19.5, 19.0), (), first.bounds, grid=first)
    plan(sc, margin=0.22, seed=4)
    occ2 = _room_map([(250, 250)])
    after = OccupancyMap(occ2, 0.05, previous=first)
    fresh = OccupancyMap(occ2, 0.05)
    ra = plan(Scene((1.0, 1.0), (19.5, 19.0), (), after.bounds, grid=after), margin=0.22, seed=4)
    rf = plan(Scene((1.0, 1.0), (19.5, 19.0), (), fresh.bounds, grid=fresh), margin=0.22, seed=4)
    assert ra.success and np.array_equal(ra.path, rf.path)


def test_exposed_squares_after_another_map_are_a_new_maps():
    rng = np.random.default_rng(5)
    patched = 0
    for _ in range(200):
        h, w = rng.integers(3, 30, 2)
        before = OccupancyMap(rng.random((h, w)) > 0.6, 0.1)
        before.exposed_squares()
        occ = _changed(rng, before.occupied, lambda s: rng.random(s) > 0.5)
        after = OccupancyMap(occ, 0.1, previous=before)
        patched += after._prior_exposed is not None
        fresh = OccupancyMap(occ, 0.1)
        assert np.array_equal(after.exposed_squares(), fresh.exposed_squares())
        assert np.array_equal(after.exposed_index(), fresh.exposed_index())
        assert after._prior_exposed is None
    assert patched == 200
