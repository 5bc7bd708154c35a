"""
Occupancy maps.

Free space as the map says, exact certificates, routes that keep the margin, fail fast.

Paths are checked against the map's own occupied cells with an independent segment-to-square
distance written here (not the planner's model of them).
"""

import math
import os

import numpy as np
import pytest

from mpa_planner.core import (
    InvalidValueError,
    OccupiedError,
    PathCost,
    load_map_file,
    plan,
    plan_through,
    scene_from_grid,
    spline_clearance,
)
from mpa_planner.core.geometry import piece_coefficients
from mpa_planner.core.synthetic_maps import rooms
from mpa_planner.core.route import find_route

MAPS_DIR = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "maps")


def _point_box(px, py, x0, x1, y0, y1):
    dx = np.maximum(np.maximum(x0 - px, px - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - py, py - y1), 0.0)
    return np.hypot(dx, dy)


def _point_segment(px, py, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    t = np.clip(((px - ax) * ex + (py - ay) * ey) / ee, 0.0, 1.0) if ee > 0 else 0.0
    return np.hypot(px - (ax + t * ex), py - (ay + t * ey))


def _crosses(ax, ay, bx, by, x0, x1, y0, y1):
    """Tell whether the segment meets the boxes (Liang-Barsky, vectorised over boxes)."""
    t0, t1 = np.zeros_like(x0), np.ones_like(x0)
    ok = np.ones(x0.shape, dtype=bool)
    for p, q in (
        (-(bx - ax), ax - x0),
        (bx - ax, x1 - ax),
        (-(by - ay), ay - y0),
        (by - ay, y1 - ay),
    ):
        if p == 0:
            ok &= q >= 0
            continue
        r = q / p
        if p < 0:
            t0 = np.maximum(t0, r)
        else:
            t1 = np.minimum(t1, r)
    return ok & (t0 <= t1)


def point_clearance(points, occupied, res, origin=(0.0, 0.0)):
    """Smallest distance from points ``(K, 2)`` to the occupied cells' squares."""
    rows, cols = np.nonzero(occupied)
    x0, y0 = origin[0] + cols * res, origin[1] + rows * res
    return min(float(_point_box(px, py, x0, x0 + res, y0, y0 + res).min()) for px, py in points)


def true_clearance(poly, occupied, res, origin=(0.0, 0.0)):
    """
    Return the exact distance from the polyline ``(K, 2)`` to the occupied cells' squares.

    0 where it touches or enters one.
    """
    rows, cols = np.nonzero(occupied)
    x0 = origin[0] + cols * res
    y0 = origin[1] + rows * res
    x1, y1 = x0 + res, y0 + res
    best = np.inf
    for (ax, ay), (bx, by) in zip(poly[:-1], poly[1:]):
        if _crosses(ax, ay, bx, by, x0, x1, y0, y1).any():
            return 0.0
        d = np.minimum(_point_box(ax, ay, x0, x1, y0, y1), _point_box(bx, by, x0, x1, y0, y1))
        for cx, cy in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
            d = np.minimum(d, _point_segment(cx, cy, ax, ay, bx, by))
        best = min(best, float(d.min()))
    return best


def _door_map(door=1, thickness=1):
    g = np.zeros((21, 21), dtype=np.int8)
    g[10:10 + thickness, :] = 100
    g[10:10 + thickness, 10:10 + door] = 0
    return g


def test_centre_clearance_is_exact_against_brute_force():
    rng = np.random.default_rng(0)
    g = (rng.random((30, 40)) < 0.15).astype(np.int8) * 100
    sc = scene_from_grid(g, 0.2, (1.0, -2.0), start=(1.1, -1.9), goal=(1.3, -1.9))
    clr = sc.grid.centre_clearance()
    rows, cols = np.nonzero(g >= 65)
    for i, j in zip(*np.nonzero(g < 65)):
        px, py = 1.0 + (j + 0.5) * 0.2, -2.0 + (i + 0.5) * 0.2
        bf = _point_box(
            px,
            py,
            1.0 + cols * 0.2,
            1.0 + (cols + 1) * 0.2,
            -2.0 + rows * 0.2,
            -2.0 + (rows + 1) * 0.2,
        ).min()
        assert clr[i, j] == pytest.approx(bf, abs=1e-6)


def test_a_one_cell_door_admits_margins_up_to_half_a_cell():
    for margin, ok in ((0.0, True), (0.3, True), (0.45, True), (0.49, True), (0.51, False)):
        sc = scene_from_grid(_door_map(), 1.0, start=(10.5, 3.0), goal=(10.5, 18.0))
        res = plan(sc, margin=margin, seed=1)
        if ok:
            assert res.success, (margin, res.message)
            assert res.min_clearance >= margin
            assert true_clearance(res.path, sc.grid.occupied, 1.0) >= margin - 1e-9
        else:
            assert res.status == "unreachable" and not res.feasible and res.evaluations == 0
            assert f"no path exists at margin {margin:g}" in res.message


def test_unreachable_is_said_at_once_with_the_reason():
    g = np.zeros((400, 400), dtype=np.int8)
    g[200, :] = 100  # a wall right across
    sc = scene_from_grid(g, 0.05, start=(1.0, 1.0), goal=(19.0, 19.0))
    res = plan(sc, margin=0.1, seed=0)
    assert res.status == "unreachable" and not res.success and res.iterations == 0
    # (a wall with no gap: at any margin)
    assert "no path exists at any margin" in res.message and "no free cells join" in res.message
    g[200, 100:104] = 0  # a door of 0.2 m: too narrow at a margin of 0.15 m
    res = plan(scene_from_grid(g, 0.05, start=(1.0, 1.0), goal=(19.0, 19.0)), margin=0.15, seed=0)
    assert res.status == "unreachable" and res.iterations == 0
    assert "no path exists at margin 0.15" in res.message and "not connected" in res.message
    assert plan(
        scene_from_grid(g, 0.05, start=(1.0, 1.0), goal=(19.0, 19.0)), margin=0.05, seed=0
    ).success


@pytest.mark.parametrize("margin_cells", [0.0, 0.25, 0.45])
def test_every_route_seed_keeps_the_margin_on_one_cell_walls(margin_cells):
    g, res = rooms(seed=2, n_rooms=6, room=10, door_max=2)
    rng = np.random.default_rng(7)
    sc0 = scene_from_grid(g, res, start=(1.5, 1.5), goal=(2.5, 2.5))
    clr = sc0.grid.centre_clearance()
    free = np.argwhere(clr > margin_cells * res)
    checked = 0
    for _ in range(12):
        (i0, j0), (i1, j1) = free[rng.integers(len(free), size=2)]
        sc = sc0.with_endpoints((j0 + 0.5, i0 + 0.5), (j1 + 0.5, i1 + 0.5))
        route = find_route(sc, margin_cells * res)
        if not route.found:
            continue
        checked += 1
        assert np.allclose(route.path[0], sc.start) and np.allclose(route.path[-1], sc.goal)
        assert true_clearance(route.path, sc.grid.occupied, res) >= margin_cells * res - 1e-9
        steps = np.hypot(*np.diff(route.path, axis=0).T)
        assert route.length == pytest.approx(steps.sum())
    assert checked >= 8


def test_plans_on_rooms_keep_the_margin_against_the_cells():
    g, res = rooms(seed=4, n_rooms=5, room=12, door_max=3)
    sc = scene_from_grid(g, res, start=(2.5, 2.5), goal=(55.5, 57.5))
    for margin in (0.0, 0.25):
        r = plan(sc, margin=margin, seed=3)
        if r.feasible:  # feasible => the cells agree
            assert true_clearance(r.path, sc.grid.occupied, res) >= margin - 1e-9
            # the path's points lie on the curve: the certificate is at most their distance
            assert r.min_clearance <= point_clearance(r.path, sc.grid.occupied, res) + 1e-9
        assert r.success, r.message


@pytest.mark.slow
def test_certified_terms_are_sound_on_squares():
    """V == 0 => the whole curve keeps the margin, for many random curves near walls."""
    g = _door_map(door=3, thickness=2)
    sc = scene_from_grid(g, 0.5, start=(5.25, 1.0), goal=(5.25, 9.5))
    rng = np.random.default_rng(11)
    for margin in (0.0, 0.2):
        cost = PathCost(sc, 3, 12, margin=margin)
        base = np.array([5.2, 3.5, 5.3, 5.5, 5.25, 7.5])
        X = base + rng.normal(0.0, 0.25, (4000, 6))
        t = cost.terms(X)
        ok = np.flatnonzero(t.violation == 0)
        assert 20 < len(ok) < len(X)
        for k in ok[:60]:
            knots = np.r_[complex(*sc.start), X[k, 0::2] + 1j * X[k, 1::2], complex(*sc.goal)]
            coef = piece_coefficients(cost.basis, knots)
            clr = spline_clearance(
                coef, cost.basis.knots_t, np.zeros((0, 3)), squares=sc.square_array
            )
            assert clr.lower >= margin
            # the curve itself, densely, against every occupied cell
            u = np.linspace(0, 1, 2001)
            piece = np.clip(
                np.searchsorted(cost.basis.knots_t, u, side="right") - 1, 0, coef.shape[1] - 1
            )
            w = u - cost.basis.knots_t[piece]
            z = ((coef[0, piece] * w + coef[1, piece]) * w + coef[2, piece]) * w + coef[3, piece]
            assert (
                true_clearance(np.column_stack([z.real, z.imag]), sc.grid.occupied, 0.5)
                >= margin - 1e-9
            )


def test_reported_clearance_never_exceeds_the_distance_to_the_cells():
    g, res = rooms(seed=5, n_rooms=4, room=8, door_max=2)
    sc = scene_from_grid(g, res, start=(1.5, 1.5), goal=(29.5, 30.5))
    r = plan(sc, margin=0.1, seed=0)
    assert r.success, r.message
    assert r.min_clearance <= point_clearance(r.path, sc.grid.occupied, res) + 1e-9
    assert r.path_clearance == pytest.approx(
        true_clearance(r.path, sc.grid.occupied, res), abs=1e-9
    )


def test_scene_from_grid_conventions_and_errors():
    g = np.zeros((4, 6), dtype=np.int8)
    g[1, 2] = 100
    g[3, 5] = -1
    sc = scene_from_grid(g, 0.5, (10.0, 20.0), start=(10.1, 20.1), goal=(12.9, 21.9))
    assert sc.bounds == ((10.0, 13.0), (20.0, 22.0))
    occ = sc.grid.occupied
    assert occ[1, 2] and occ[3, 5] and occ.sum() == 2  # unknown is occupied by default
    with pytest.raises(OccupiedError, match="start"):
        scene_from_grid(g, 0.5, (10.0, 20.0), start=(11.25, 20.75), goal=(12.9, 21.9)).check_clear(
            0.0
        )
    free_unknown = scene_from_grid(
        g, 0.5, (10.0, 20.0), start=(10.1, 20.1), goal=(12.9, 21.9), unknown_is_occupied=False
    )
    assert free_unknown.grid.occupied.sum() == 1
    for kwargs, field in (
        (dict(data=np.zeros((2, 2), float)), "data"),
        (dict(data=np.full((2, 2), 101)), "data[0, 0]"),
        (dict(resolution=0.0), "resolution"),
        (dict(origin=(0, 0, 0.3)), "origin.yaw"),
        (dict(occupied_threshold=200), "occupied_threshold"),
    ):
        args = dict(data=np.zeros((2, 2), dtype=np.int8), resolution=1.0, origin=(0.0, 0.0))
        args.update(kwargs)
        with pytest.raises(InvalidValueError) as e:
            scene_from_grid(
                args.pop("data"),
                args.pop("resolution"),
                args.pop("origin"),
                start=(0.5, 0.5),
                goal=(1.5, 1.5),
                **args,
            )
        assert e.value.field == field


@pytest.mark.skipif(not os.path.isdir(MAPS_DIR), reason="../shared/maps is not here")
def test_map_server_files_read_as_map_server_does():
    data, res, origin = load_map_file(os.path.join(MAPS_DIR, "turtlebot3_world.yaml"))
    assert data.shape == (384, 384) and res == pytest.approx(0.05) and origin[:2] == (-10.0, -10.0)
    assert set(np.unique(data)) <= {-1, 0, 100}
    # trinary: p = (255 - v) / 255 against the thresholds, image flipped (row 0 at the bottom)
    with open(os.path.join(MAPS_DIR, "turtlebot3_world.pgm"), "rb") as f:
        raw = f.read()
    pix = np.frombuffer(raw[-384 * 384:], dtype=np.uint8).reshape(384, 384)[::-1]
    p = (255.0 - pix) / 255.0
    assert np.array_equal(data == 100, p > 0.65) and np.array_equal(data == 0, p < 0.196)
    depot, _, _ = load_map_file(os.path.join(MAPS_DIR, "depot.yaml"))
    assert depot.shape == (307, 604)


@pytest.mark.skipif(not os.path.isdir(MAPS_DIR), reason="../shared/maps is not here")
def test_turtlebot3_world_plans_keep_the_margin_against_the_cells():
    data, res, origin = load_map_file(os.path.join(MAPS_DIR, "turtlebot3_world.yaml"))
    sc = scene_from_grid(data, res, origin, start=(-2.0, -0.5), goal=(1.5, 0.5))
    r = plan(sc, margin=0.15, seed=0)
    assert r.success, r.message
    assert true_clearance(r.path, sc.grid.occupied, res, origin[:2]) >= 0.15 - 1e-9
    assert math.isclose(r.path[0][0], -2.0) and math.isclose(r.path[-1][1], 0.5)


def test_margin_zero_never_passes_through_a_wall_nor_starts_inside_one():
    """The distance to a cell square is 0 inside it as on it: margin 0 must still keep out."""
    data = np.zeros((20, 20), dtype=np.int8)
    data[:, 10] = 100  # a full 1-cell wall
    sc = scene_from_grid(data, 1.0, start=(3.5, 10.5), goal=(16.5, 10.5))
    res = plan(sc, margin=0.0, seed=1)
    assert not res.success and res.status == "unreachable"
    data[12, 10] = 0  # a door: now it plans, through the door
    sc = scene_from_grid(data, 1.0, start=(3.5, 10.5), goal=(16.5, 10.5))
    res = plan(sc, margin=0.0, seed=1)
    assert res.success
    crossing = res.path[np.argmin(np.abs(res.path[:, 0] - 10.5))]
    assert 12.0 <= crossing[1] <= 13.0
    with pytest.raises(OccupiedError):
        scene_from_grid(data, 1.0, start=(10.5, 3.5), goal=(16.5, 10.5)).check_clear(0.0)


def test_path_spacing_gives_evenly_spaced_poses_that_keep_the_margin():
    data = np.zeros((40, 40), dtype=np.int8)
    data[10:30, 20] = 100
    sc = scene_from_grid(data, 0.05, start=(0.3, 1.0), goal=(1.7, 1.0))
    for spacing in (0.05, 0.2):
        res = plan(sc, margin=0.1, seed=2, path_spacing=spacing)
        assert res.success
        seg = np.hypot(*np.diff(res.path, axis=0).T)
        assert seg.max() <= spacing + 1e-9  # halved where a chord would cut the margin
        assert seg.min() >= 0.99 * seg.max()  # even, within one spacing's rounding
        assert res.path_clearance >= 0.1
        assert np.allclose(res.path[0], sc.start) and np.allclose(res.path[-1], sc.goal)
        assert seg.sum() == pytest.approx(res.length, rel=2e-3)
    with pytest.raises(InvalidValueError):
        plan(sc, margin=0.1, path_spacing=0.0)


def test_plan_through_refuses_legs_that_do_not_join():
    data = np.zeros((20, 20), dtype=np.int8)
    a = scene_from_grid(data, 1.0, start=(1.5, 1.5), goal=(10.5, 10.5))
    b = scene_from_grid(data, 1.0, start=(10.5, 11.5), goal=(18.5, 1.5))
    with pytest.raises(InvalidValueError, match=r"legs\[1\]\.start"):
        plan_through([a, b])
    res = plan_through([a, b.with_endpoints(start=(10.5, 10.5))], seed=4)
    assert res.success and res.settings["legs"] == 2
    assert np.allclose(res.path[0], (1.5, 1.5)) and np.allclose(res.path[-1], (18.5, 1.5))


def test_a_grid_route_tries_quick_attempts_first_and_the_full_budget_only_when_they_fail(
    monkeypatch,
):
    import mpa_planner.core.planner as planner
    from mpa_planner.core.seeding import FLANK_CELLS

    data = np.zeros((40, 40), dtype=np.int8)
    data[10:30, 20] = 100
    sc = scene_from_grid(data, 0.05, start=(0.3, 1.0), goal=(1.7, 1.0))
    res = plan(sc, margin=0.1, seed=2)
    assert res.success and res.settings["attempts"] == 1
    assert (res.settings["num_agents"], res.settings["max_iterations"]) == (
        planner.GRID_QUICK_AGENTS, planner.GRID_QUICK_ITERATIONS)
    assert res.settings["flank_cells"] == FLANK_CELLS
    res = plan(sc, margin=0.1, seed=2, num_agents=20)  # told: one attempt, as told
    assert res.settings["attempts"] == 1 and res.settings["num_agents"] == 20
    assert res.settings["max_iterations"] == 150
    res = plan(sc, margin=0.1, seed=2, flank_cells=1.0)  # told the flank: one attempt
    assert res.settings["attempts"] == 1 and res.settings["num_agents"] == 20
    assert res.settings["flank_cells"] == 1.0
    with pytest.raises(InvalidValueError, match="flank_cells"):
        plan(sc, margin=0.1, flank_cells=0.0)

    for fail_first in (1, 2):
        calls, real, once = [], planner.plan, planner._plan_once

        def failing(scene, args, seed, *rest):
            calls.append((args.num_agents, args.max_iterations, args.flank_cells, seed))
            out = once(scene, args, seed, *rest)
            if len(calls) <= fail_first:  # as if that attempt had certified nothing
                out.feasible = False
            return out

        monkeypatch.setattr(planner, "_plan_once", failing)  # what the attempts call
        res = real(sc, margin=0.1, seed=2)
        monkeypatch.setattr(planner, "_plan_once", once)
        quick = (planner.GRID_QUICK_AGENTS, planner.GRID_QUICK_ITERATIONS)
        attempts = [quick + (FLANK_CELLS, 2), quick + (planner.TIGHT_FLANK_CELLS, 2),
                    (20, 150, FLANK_CELLS, 2)]  # from the same seed, the full budget last
        assert calls == attempts[:fail_first + 1]
        assert res.success and res.settings["attempts"] == fail_first + 1
        # every attempt's work is counted; each ran at least the stall's iterations
        stall = planner.GRID_STALL_ITERATIONS
        assert res.iterations == len(res.history) >= (fail_first + 1) * 2 * (stall + 1)
    # the planner's own budget ends when it stalls; a budget the caller gives runs in full
    told = real(sc, margin=0.1, seed=2, num_agents=20, max_iterations=150, refine=100)
    assert told.iterations == 250 and res.iterations < told.iterations


def test_a_map_keeps_its_route_structures_for_the_last_margins_only():
    # the free cells and components of a margin are kept on the map (a robot plans at one
    # margin), for the PER_MARGIN_KEPT latest margins; the routes are those of a fresh map
    from mpa_planner.core import grid as grid_mod

    data = rooms(0)[0]
    sc = scene_from_grid(data, 1.0, start=(3.5, 3.5), goal=(500.5, 500.5))
    fresh = [find_route(scene_from_grid(data, 1.0, start=(3.5, 3.5), goal=(500.5, 500.5)), m)
             for m in (0.25, 0.3)]
    for _ in range(2):
        again = [find_route(sc, m) for m in (0.25, 0.3)]
        for a, b in zip(fresh, again):
            assert a.found and np.array_equal(a.path, b.path)
    assert list(sc.grid.kept_margins()) == [0.25, 0.3]
    find_route(sc, 0.35)
    kept = sc.grid.kept_margins()
    assert len(kept) == grid_mod.PER_MARGIN_KEPT and 0.25 not in kept
    for m in (0.6, 0.35):  # evicted or not, the answers of a fresh map
        fresh = find_route(scene_from_grid(data, 1.0, start=(3.5, 3.5), goal=(500.5, 500.5)), m)
        got = find_route(sc, m)
        assert got.status == fresh.status and np.array_equal(got.path, fresh.path)
