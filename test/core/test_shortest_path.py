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


def _touched(di, dj, samples=2001):
    """Return the cells (row, col) relative to a step's start that its closed segment touches."""
    t = np.linspace(0.0, 1.0, samples)
    out = set()
    for r, c in zip(di * t, dj * t):
        rows = {int(np.floor(r + 0.5)), int(np.ceil(r - 0.5))}  # both on a boundary
        cols = {int(np.floor(c + 0.5)), int(np.ceil(c - 0.5))}
        out.update(itertools.product(rows, cols))
    return sorted(out)


def _reference_cells_graph(allowed, res, cost=None):
    """
    Return the cells' graph by its definition, cell by cell: ``{(a, b): weight}`` of flat cells.

    A step joins two cell centres 1, sqrt 2 or sqrt 5 cells apart (16 directions) when every
    cell its segment touches, corners included, is allowed; it weighs its length, times the mean
    of its end cells' costs when there are costs.
    """
    h, w = allowed.shape
    steps = [(di, dj) for di in range(-2, 3) for dj in range(-2, 3)
             if (di, dj) != (0, 0) and max(abs(di), abs(dj)) <= 2
             and sorted((abs(di), abs(dj))) in ([0, 1], [1, 1], [1, 2])]
    assert len(steps) == 16
    touched = {step: _touched(*step) for step in steps}
    out = {}
    for (i, j) in zip(*np.nonzero(allowed)):
        for di, dj in steps:
            cells = [(i + a, j + b) for a, b in touched[di, dj]]
            if all(0 <= r < h and 0 <= c < w and allowed[r, c] for r, c in cells):
                a, b = i * w + j, (i + di) * w + j + dj
                wt = res * np.hypot(di, dj)
                if cost is not None:
                    wt *= 0.5 * (cost.flat[a] + cost.flat[b])
                out[a, b] = wt
    return out


@pytest.mark.parametrize("seed", range(6))
def test_the_cells_search_bounded_by_distance_finds_the_shortest_chain(seed):
    """
    The cells' graph is the graph of its definition, and its bounded search finds a shortest chain.

    The graph is built cell by cell from its definition here (:func:`_reference_cells_graph`) and
    compared step by step; the search is bounded (a few times the ends' straight distance, grown
    until a target is reached): its chain weighs what an unbounded search of the reference graph
    finds, with its sources' and targets' join distances (every one of several, some repeated),
    on a serpentine whose route is ~10 times the straight distance and on random maps.
    """
    from scipy.sparse import coo_matrix

    from mpa_planner.core.route import _GridGraph

    rng = np.random.default_rng(seed)
    n = 60
    if seed == 0:  # a serpentine: walls with a gap at alternating ends
        allowed = np.ones((n, n), bool)
        for r in range(4, n - 4, 6):
            allowed[r, :] = False
            allowed[r, (1 if (r // 6) % 2 else n - 3):][:2] = True
        src_cells, dst_cells = [(1, n // 2)], [(n - 2, n // 2)]
    else:
        allowed = rng.random((n, n)) > 0.3
        src_cells = [tuple(rng.integers(n, size=2)) for _ in range(1 + seed % 3)]
        dst_cells = [tuple(rng.integers(n, size=2)) for _ in range(1 + seed // 2)]
        if seed >= 4:  # a repeated source at a nearer join
            src_cells.append(src_cells[0])
        for cell in src_cells + dst_cells:
            allowed[cell] = True
    cost = 1.0 + rng.random((n, n)) if seed in (3, 5) else None
    joined = seed >= 2
    s = np.array([np.ravel_multi_index(c, (n, n)) for c in src_cells])
    g = np.array([np.ravel_multi_index(c, (n, n)) for c in dst_cells])
    s_d = rng.uniform(0.0, 0.1, len(s)) if joined else np.zeros(len(s))
    g_d = rng.uniform(0.0, 0.1, len(g)) if joined else np.zeros(len(g))
    graph = _GridGraph(allowed, 0.05, cell_cost=cost)
    chain = graph.shortest(s, s_d, g, g_d)

    ref = _reference_cells_graph(allowed, 0.05, cost)
    built = graph.cells_graph().tocoo()
    nodes = graph.nodes
    got = {(int(nodes[a]), int(nodes[b])): wt
           for a, b, wt in zip(built.row, built.col, built.data)}
    assert got.keys() == ref.keys() and built.nnz == len(ref)
    assert all(got[k] == pytest.approx(ref[k], rel=1e-12) for k in ref)

    # the reference search: a source node joined to the sources, a target node to the targets
    m = n * n
    pairs = list(ref.items())
    rows = [a for (a, _), _ in pairs] + [m] * len(s) + list(g)
    cols = [b for (_, b), _ in pairs] + list(s) + [m + 1] * len(g)
    wts = [wt for _, wt in pairs] + list(np.maximum(s_d, 1e-12)) + list(np.maximum(g_d, 1e-12))
    best_by = {}
    for r, c, wt in zip(rows, cols, wts):  # the lightest of repeated joins (COO would add them)
        best_by[r, c] = min(wt, best_by.get((r, c), np.inf))
    keys = list(best_by)
    full = coo_matrix(([best_by[k] for k in keys], ([k[0] for k in keys], [k[1] for k in keys])),
                      shape=(m + 2, m + 2)).tocsr()
    best = dijkstra(full, directed=True, indices=m)[m + 1]
    if not np.isfinite(best):
        assert chain is None
        return
    assert chain is not None and chain[0] in s and chain[-1] in g
    weight = sum(ref[a, b] for a, b in zip(chain[:-1], chain[1:]))
    weight += s_d[s == chain[0]].min() * joined + g_d[g == chain[-1]].min() * joined
    assert weight == pytest.approx(best, rel=1e-9, abs=1e-11)
    if seed == 0:
        assert best > 8 * 0.05 * np.hypot(*np.subtract(src_cells[0], dst_cells[0]))
