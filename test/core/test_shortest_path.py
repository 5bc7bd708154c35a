"""Exact tangent-graph shortest path against closed forms and polygon bounds."""

import itertools

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from mpa_planner.core import Scene
from mpa_planner.core.geometry import polyline_clearance
from mpa_planner.core.shortest_path import shortest_path


def test_no_obstacles_straight_line():
    sp = shortest_path(Scene((1, 2), (-3, 5), []))
    assert sp.reachable and sp.length == pytest.approx(5.0)


def test_single_circle_between_start_and_goal_closed_form():
    # start (-d, 0), goal (d, 0), circle r at the origin: 2 sqrt(d^2 - r^2) + r (pi - 2 acos(r/d))
    for d, r in [(2.0, 1.0), (5.0, 0.5), (1.5, 1.4)]:
        sp = shortest_path(Scene((-d, 0), (d, 0), [(0, 0, r)]))
        exact = 2 * np.sqrt(d * d - r * r) + r * (np.pi - 2 * np.arccos(r / d))
        assert sp.length == pytest.approx(exact, rel=1e-12)
        clr, _ = polyline_clearance(sp.path[:, 0] + 1j * sp.path[:, 1], np.array([[0, 0, r]]))
        assert clr >= -1e-12


def test_margin_inflates():
    a = shortest_path(Scene((-2, 0), (2, 0), [(0, 0, 0.5)]), margin=0.5)
    b = shortest_path(Scene((-2, 0), (2, 0), [(0, 0, 1.0)]))
    assert a.length == pytest.approx(b.length, rel=1e-12)


def test_overlapping_circles_wall():
    # two overlapping circles forming a wall across y = 0; the path must go round both
    obs = [(0, 0.6, 0.8), (0, -0.6, 0.8)]
    sp = shortest_path(Scene((-3, 0), (3, 0), obs))
    assert sp.reachable and sp.length > 6.0
    clr, _ = polyline_clearance(sp.path[:, 0] + 1j * sp.path[:, 1], np.array(obs))
    assert clr >= -1e-9
    # symmetric scene: going over or under is the same length; compare against the polygon bounds
    lo, hi = _polygon_bounds(Scene((-3, 0), (3, 0), obs), sides=32)
    assert lo - 1e-9 <= sp.length <= hi + 1e-9


def test_start_enclosed_is_unreachable():
    ring = [
        (2 * np.cos(a), 2 * np.sin(a), 0.7) for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ]
    sp = shortest_path(Scene((0, 0), (6, 0), ring))
    assert not sp.reachable and sp.length == np.inf
    assert not shortest_path(Scene((0, 0), (6, 0), [(0, 0, 1)])).reachable


def test_bounds_respected():
    # a wide circle that leaves only the route through y < 0, since y > 0 is cut by the bounds
    sc = Scene((-3, 0), (3, 0), [(0, 0.5, 1.5)], bounds=((-4, 4), (-4, 1.9)))
    sp = shortest_path(sc)
    assert np.all(sp.path[:, 1] <= 1.9 + 1e-9)
    assert np.min(sp.path[:, 1]) < -0.9


def _enters_convex(a, b, poly, eps=1e-9):
    """Tell whether segment a-b passes through the CCW convex polygon's interior (Cyrus-Beck)."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for k in range(len(poly)):
        e = poly[(k + 1) % len(poly)] - poly[k]
        # inside: cross(e, z - p_k) > 0
        num = e.real * (a - poly[k]).imag - e.imag * (a - poly[k]).real
        den = e.real * d.imag - e.imag * d.real
        if abs(den) < 1e-15:
            if num <= eps:
                return False
            continue
        t = -num / den
        if den > 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t1 - t0 <= eps:
            return False
    # the clipped piece must be strictly inside (not just along an edge)
    mid = a + 0.5 * (t0 + t1) * d
    return all(
        (poly[(k + 1) % len(poly)] - poly[k]).real * (mid - poly[k]).imag
        - (poly[(k + 1) % len(poly)] - poly[k]).imag * (mid - poly[k]).real
        > eps
        for k in range(len(poly))
    )


def _polygon_graph_length(start, goal, polys):
    """
    Visibility graph over convex polygons (independent implementation).

    Exact shortest path among them.
    """
    nodes = [complex(*start), complex(*goal)] + [v for p in polys for v in p]
    nodes = np.array(nodes)
    n = len(nodes)
    W = np.full((n, n), np.inf)
    for i, j in itertools.combinations(range(n), 2):
        a, b = nodes[i], nodes[j]
        ok = True
        for p in polys:
            if _enters_convex(a, b, p):
                ok = False
                break
        if ok:
            W[i, j] = W[j, i] = abs(b - a)
    W[np.isinf(W)] = 0
    dist = dijkstra(W, directed=False, indices=0)
    return dist[1]


def _polygon_bounds(scene, sides=96):
    """Return lower (inscribed polygons) and upper (circumscribed) bounds of the optimum."""
    ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    obs = scene.obstacle_array
    inner = [[complex(x, y) + r * np.exp(1j * a) for a in ang] for x, y, r in obs]
    outer = [
        [complex(x, y) + r / np.cos(np.pi / sides) * np.exp(1j * a) for a in ang]
        for x, y, r in obs
    ]
    return (
        _polygon_graph_length(scene.start, scene.goal, inner),
        _polygon_graph_length(scene.start, scene.goal, outer),
    )


@pytest.mark.parametrize("case", range(4))
def test_random_scenes_between_polygon_bounds(case):
    rng = np.random.default_rng(100 + case)
    obs = []
    while len(obs) < 4:
        x, y, r = rng.uniform(1, 7), rng.uniform(1, 7), rng.uniform(0.4, 1.2)
        if np.hypot(x, y) > r + 0.2 and np.hypot(x - 8, y - 8) > r + 0.2:
            obs.append((x, y, r))
    sc = Scene((0, 0), (8, 8), obs)
    sp = shortest_path(sc)
    lo, hi = _polygon_bounds(sc, sides=24)
    assert lo - 1e-9 <= sp.length <= hi + 1e-9
    assert hi - lo < 0.03 * sp.length


def test_grid_route_bounds_the_exact_length_and_sees_enclosure(monkeypatch):
    from mpa_planner.core import route as route_mod
    from mpa_planner.core import scenes

    monkeypatch.setattr(route_mod, "EXACT_ROUTE_MAX_CIRCLES", 0)  # the raster route on circles
    for name in ("1a", "1b", "4c"):
        sc = scenes.get(name)
        for margin in (0.0, 0.1):
            route = route_mod.find_route(sc, margin)
            assert route.method == "grid" and route.found
            exact = shortest_path(sc, margin=margin).length
            length = float(np.sum(np.hypot(*np.diff(route.path, axis=0).T)))
            # taut (line-of-sight shortened) routes on 0.05 m cells: never shorter than the exact
            # optimum, and at most the 8-connected grid's 1 / cos(22.5 deg) longer (a gap narrower
            # than a cell beyond the margin may close on the raster)
            assert exact - 1e-9 <= length <= 1.0824 * exact and abs(length - route.length) < 1e-9
            assert tuple(route.path[0]) == sc.start and tuple(route.path[-1]) == sc.goal
    ring = [
        (2 * np.cos(a), 2 * np.sin(a), 0.7) for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ]
    r = route_mod.find_route(Scene((0, 0), (6, 0), ring), 0.0)
    assert r.status == "unreachable" and "no path exists at margin 0" in r.message


@pytest.mark.parametrize("target_cells", [10_000, 60])  # blocks of 2 and of 5-6 cells a side
def test_coarse_blocks_count_open_cells_joins_and_mean_costs_as_a_cell_by_cell_count(
        monkeypatch, target_cells):
    """The coarse graph's blocks, partial ones at the far edges included, against plain loops."""
    from mpa_planner.core import route
    from mpa_planner.core.route import _Blocks

    monkeypatch.setattr(route, "COARSE_TARGET_CELLS", target_cells)
    rng = np.random.default_rng(3)
    for h, w in [(37, 53), (60, 41), (9, 200)]:
        comp = rng.random((h, w)) < 0.6
        cost = 1.0 + rng.random((h, w))
        b = _Blocks(comp, 0.1, cost)
        f, (hb, wb) = b.f, b.shape
        g = b.graph
        r0, c0 = g.offset
        for i, j in itertools.product(range(hb), range(wb)):
            cells = comp[i * f:(i + 1) * f, j * f:(j + 1) * f]
            ri, cj = i - r0, j - c0
            inside = 0 <= ri < g.allowed.shape[0] and 0 <= cj < g.allowed.shape[1]
            assert (inside and g.allowed[ri, cj]) == bool(cells.any())
            if cells.any():
                mean = cost[i * f:(i + 1) * f, j * f:(j + 1) * f][cells].mean()
                assert g.cell_cost[ri * g.allowed.shape[1] + cj] == pytest.approx(mean, rel=1e-12)
            if inside and j + 1 < wb and cj + 1 < g.allowed.shape[1]:  # the edge to the right
                rows, e = slice(i * f, (i + 1) * f), (j + 1) * f
                facing = e < w and (comp[rows, e - 1] & comp[rows, e]).any()
                both = g.allowed[ri, cj] and g.allowed[ri, cj + 1]
                assert g.right[ri, cj] == (both and facing)
            if inside and i + 1 < hb and ri + 1 < g.allowed.shape[0]:  # the edge above
                cols, e = slice(j * f, (j + 1) * f), (i + 1) * f
                facing = e < h and (comp[e - 1, cols] & comp[e, cols]).any()
                both = g.allowed[ri, cj] and g.allowed[ri + 1, cj]
                assert g.up[ri, cj] == (both and facing)


def test_a_goal_walled_off_on_the_map_is_unreachable_before_any_distance_field():
    """Start and goal in different free components: unreachable at once, whatever the margin."""
    from mpa_planner.core import scene_from_grid
    from mpa_planner.core.planner import plan

    occ = np.zeros((300, 300), dtype=np.int8)
    occ[100:141, 100:141] = 100
    occ[110:131, 110:131] = 0  # a room with no door around the goal
    for margin in (0.0, 0.2):
        scene = scene_from_grid(occ, 0.05, (0.0, 0.0), start=(1.0, 1.0), goal=(6.0, 6.0))
        res = plan(scene, margin=margin, seed=0)
        assert res.status == "unreachable" and not res.success
        assert "no free cells join" in res.message
    occ[120, 100:111] = 0  # a door: the same goal is planned
    scene = scene_from_grid(occ, 0.05, (0.0, 0.0), start=(1.0, 1.0), goal=(6.0, 6.0))
    assert plan(scene, margin=0.0, seed=0).success


@pytest.mark.parametrize("seed", range(4))
def test_the_cells_search_bounded_by_distance_finds_the_shortest_chain(seed):
    """
    A bounded search of the cells' graph finds what an unbounded one finds.

    The search is bounded (a few times the ends' straight distance, grown until a target is
    reached): its chain weighs what an unbounded search of the same graph finds, on a serpentine
    whose route is ~10 times the straight distance and on random maps.
    """
    from mpa_planner.core.route import _GridGraph

    rng = np.random.default_rng(seed)
    n = 60
    if seed == 0:  # a serpentine: walls with a gap at alternating ends
        allowed = np.ones((n, n), bool)
        for r in range(4, n - 4, 6):
            allowed[r, :] = False
            allowed[r, (1 if (r // 6) % 2 else n - 3):][:2] = True
        src_cell, dst_cell = (1, n // 2), (n - 2, n // 2)
    else:
        allowed = rng.random((n, n)) > 0.3
        src_cell, dst_cell = tuple(rng.integers(n, size=2)), tuple(rng.integers(n, size=2))
        allowed[src_cell] = allowed[dst_cell] = True
    cost = 1.0 + rng.random((n, n)) if seed == 3 else None
    graph = _GridGraph(allowed, 0.05, cell_cost=cost)
    s, g = np.ravel_multi_index(src_cell, (n, n)), np.ravel_multi_index(dst_cell, (n, n))
    chain = graph.shortest(np.array([s]), np.zeros(1), np.array([g]), np.zeros(1))
    rows, cols, wts = graph._edges()
    from scipy.sparse import csr_matrix

    m = len(graph.nodes)
    full = csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(m, m))
    dist = dijkstra(full, directed=False, indices=graph.local[s])
    best = dist[graph.local[g]]
    if not np.isfinite(best):
        assert chain is None
        return
    assert chain is not None and chain[0] == s and chain[-1] == g
    local = graph.local[chain]
    steps = full.maximum(full.T).tocsr()
    weight = sum(steps[a, b] for a, b in zip(local[:-1], local[1:]))
    assert weight == pytest.approx(best, rel=1e-12)
    if seed == 0:
        assert best > 8 * 0.05 * np.hypot(*np.subtract(src_cell, dst_cell))
