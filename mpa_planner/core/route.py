"""
The route seed: a near-shortest collision-free polyline, and whether any exists (fail fast).

- Circle scenes with at most :data:`EXACT_ROUTE_MAX_CIRCLES` circles: the exact
  tangent-graph shortest path (:func:`~mpa_planner.core.shortest_path.shortest_path`).
- Maps, and larger circle scenes: a grid of cells (the map's own cells at their
  resolution; for circles a raster of the bounds, :data:`RASTER_CELLS` along the
  longer side). A cell is *traversable* when its centre keeps the margin from every
  obstacle (exactly: :meth:`~mpa_planner.core.grid.OccupancyMap.centre_clearance`
  for the map's squares, centre distances for circles). Start and goal join the
  traversable cells near them that they see. If they share no 4-connected
  component, there is no route at this margin (answered in milliseconds). Else
  Dijkstra on the 16-connected cells (a step only where every cell its segment
  touches is traversable; the graph written as compressed rows directly) gives a
  route, and line-of-sight shortcuts, each segment checked exactly against the
  obstacles, pull it taut (any-angle). On a large
  component Dijkstra runs first on blocks of cells, then on the cells near the
  blocks' route. A map keeps the traversable cells, their components and the
  block graphs of its last few margins (:meth:`~mpa_planner.core.grid.OccupancyMap.per_margin`).

Every segment of a returned route keeps the margin: the shortcuts by an exact
segment test, a grid step because a step between two adjacent cell centres that
keep the margin from every square of the lattice keeps it all along.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from .geometry import segment_box_distances, segment_distances
from .grid import OccupancyMap, near_cell_distance
from .cell_update import block_arrays, changed_box, patch_block_arrays, relabel
from .route_polish import safe_steps, shortcut
from .shortest_path import shortest_path
from .spatial import disc_box_cells

__all__ = [
    "Route",
    "RouteStatus",
    "RouteMethod",
    "find_route",
    "prepare_routes",
    "simplify",
    "SegmentChecker",
    "EXACT_ROUTE_MAX_CIRCLES",
    "RASTER_CELLS",
]

#: circle scenes up to this many circles get the exact tangent-graph route (O(K^3))
EXACT_ROUTE_MAX_CIRCLES = 30
#: a segment the lattice leaves open is judged by its points' distances to the cells around them
#: when those reach at most this many cells (else by the k-d tree's exact test)
NEAR_CELLS_MAX = 2
#: turns of a tangent-graph route: its simplification may stray this fraction of its length
TANGENT_TURN_TOLERANCE = 0.01
#: turns of a grid route (taut already): its simplification may stray this many cells
GRID_TURN_TOLERANCE = 0.25
#: cells along the longer side of the raster of a circle scene
RASTER_CELLS = 400
#: least clearance (cells) of a grid route, also at margin 0 (inside a square the distance is 0)
MIN_SQUARE_CLEARANCE = 1e-6
#: turns of a cost-aware grid route (which bends gently down the middle): how far (cells) its
#: simplification may stray
COST_TURN_TOLERANCE = 2.0
#: how far (in cells) from start and goal the cells they join may be
JOIN_RADIUS_CELLS = 2
#: above this many cells in the component, Dijkstra runs first on blocks of cells (coarse) and then
#: on the cells of the blocks along the coarse route and their neighbours (fine)
COARSE_ABOVE_CELLS = 100_000
#: blocks of the coarse search hold about this many cells of the component in all
COARSE_TARGET_CELLS = 60_000
#: blocks on each side of the coarse route whose cells the fine search may use
CORRIDOR_BLOCKS = 3


class RouteStatus(str, enum.Enum):
    """Whether a route was found (a ``str``: ``status == "ok"`` also works)."""

    OK = "ok"
    UNREACHABLE = "unreachable"


class RouteMethod(str, enum.Enum):
    """How a route was found: the exact tangent graph among circles, or a search of the cells."""

    TANGENT_GRAPH = "tangent-graph"
    GRID = "grid"


@dataclass(frozen=True)
class Route:
    """
    A route from start to goal, or why there is none.

    ``path`` ``(K, 2)`` start..goal (empty when none), ``length`` m (inf when none),
    ``status`` a :class:`RouteStatus`, ``message``, ``method`` a :class:`RouteMethod`,
    ``tolerance`` m: how far a simplification of the path may stray to count its turns (the
    tangent graph's arcs are finely sampled; a grid route is taut already); ``resolution`` m:
    the grid's cell (0 for the tangent graph).
    """

    path: np.ndarray
    length: float
    status: RouteStatus
    message: str
    method: RouteMethod
    tolerance: float = 0.0
    resolution: float = 0.0
    chain: np.ndarray | None = None

    @property
    def found(self) -> bool:
        return self.status == RouteStatus.OK

    @property
    def on_grid(self) -> bool:
        """Whether the route is a search of the cells (a map, or many circles)."""
        return self.method == RouteMethod.GRID

    @cached_property
    def corners(self) -> np.ndarray:
        """Return ``(J, 2)``: start, the turns of the path (within ``tolerance``), goal."""
        return simplify(self.path, self.tolerance)


def simplify(path: np.ndarray, tol: float) -> np.ndarray:
    """Douglas-Peucker simplification of a polyline ``(K, 2)``: the kept vertices ``(J, 2)``."""
    path = np.asarray(path, dtype=float)
    if len(path) <= 2:
        return path
    keep = np.zeros(len(path), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(path) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = path[i], path[j]
        ab = b - a
        w = path[i + 1:j] - a
        n2 = float(ab @ ab)
        if n2 > 0:
            t = np.clip(w @ ab / n2, 0.0, 1.0)
            d = np.hypot(*(w - t[:, None] * ab[None, :]).T)
        else:
            d = np.hypot(*w.T)
        k = int(np.argmax(d))
        if d[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return path[keep]


class SegmentChecker:
    """
    Signed clearance of segments to a scene's circles and squares (k-d trees of the centres).

    With the map (``grid``) the squares are first bounded from its lattice clearance along the
    segment, and computed exactly only where those bounds leave the answer open.
    """

    def __init__(self, circles: np.ndarray, squares: np.ndarray, grid=None):
        self.circles, self.squares, self.grid = circles, squares, grid
        self._ct = cKDTree(circles[:, :2]) if len(circles) else None
        #: the squares are the map's occupied cells' (then points' distances come from the cells)
        self._cells = grid is not None and len(squares) and squares is grid.exposed_squares()
        if not len(squares):
            self._st = None
        elif self._cells:
            self._st = grid.square_tree()  # (kept on the map: a query need not rebuild it)
        else:
            self._st = cKDTree(squares[:, :2])
        self._c_out = float(circles[:, 2].max()) if len(circles) else 0.0
        self._s_out = float(np.sqrt(2.0) * squares[:, 2].max()) if len(squares) else 0.0

    def _lattice(self, p, qs):
        """
        Lower and upper bounds ``(K,)`` of the clearance of segments ``p -> qs[k]`` to the squares.

        ``p`` ``(2,)`` or one start a segment ``(K, 2)``. From the map's lattice bounds at samples
        every quarter cell along each segment (the ends included), less half the sample spacing.
        """
        p = _starts(p, qs)
        d = qs - p
        lengths = np.hypot(d[:, 0], d[:, 1])
        ns = np.ceil(lengths / (0.25 * self.grid.resolution)).astype(np.intp) + 1
        starts = np.concatenate([[0], np.cumsum(ns)[:-1]])
        seg = np.repeat(np.arange(len(qs)), ns)
        t = (np.arange(ns.sum()) - starts[seg]) * (1.0 / np.maximum(ns - 1, 1))[seg]
        t[starts + ns - 1] = 1.0  # (as np.linspace: the end exactly)
        lo, hi = self.grid.clearance_bounds(p.take(seg, axis=0) + t[:, None] * d[seg])
        half = 0.5 * lengths / np.maximum(ns - 1, 1)  # every point is this near a sample
        return np.minimum.reduceat(lo, starts) - half, np.minimum.reduceat(hi, starts)

    def lattice_verdicts(self, p: np.ndarray, qs: np.ndarray, within: float) -> np.ndarray | None:
        """
        Judge segments ``p -> qs[k]`` (``qs`` ``(K, 2)``) at ``within`` by the map's lattice.

        ``p`` ``(2,)``, or one start a segment ``(K, 2)``. ``(K,)`` int8: 1 clear (clearance >=
        ``within``), 0 not, -1 open (ask :meth:`clearance`); each as :meth:`clearance` would find
        from the same samples. None without a map or with circles (then ask :meth:`clearance` for
        each).
        """
        if self.grid is None or not len(self.squares) or len(self.circles):
            return None
        lo_s, hi_s = self._lattice(p, qs)
        out = np.full(len(qs), -1, dtype=np.int8)
        out[lo_s >= within] = 1
        out[hi_s < within] = 0
        open_ = np.flatnonzero(out < 0)
        if len(open_) and self._cells and within > 0:
            out[open_] = self._cell_verdicts(_starts(p, qs)[open_], qs[open_], within)
        return out

    def _cell_verdicts(self, p, qs, within: float) -> np.ndarray:
        """
        Judge segments ``p -> qs[k]`` by the exact distances of points along them to the cells.

        ``(K,)`` int8 as :meth:`lattice_verdicts`, from :meth:`_cell_nearest`: a segment whose
        points all keep ``within^2 + l^2`` keeps ``within``; one with a point nearer than
        ``within`` does not; the rest stay open (-1).
        """
        out = np.full(len(qs), -1, dtype=np.int8)
        near = self._cell_nearest(p, qs, within)
        if near is not None:
            least, need2 = near
            out[least < within] = 0
            out[np.square(least) >= need2] = 1
        return out

    def _cell_nearest(self, p, qs, within: float):
        """
        Return ``(least (K,), need2 (K,))`` of segments ``p -> qs[k]``, or None (reach too far).

        ``least``: the exact distance to the occupied cells of the nearest of points every quarter
        cell along each segment (the ends included), where it is below ``sqrt(need2)``;
        ``need2 = within^2 + l^2``, ``l`` half the points' spacing. Along a piece between two
        points the squared distance to a union of convex sets (the occupied squares) drops at
        most by ``l^2`` below its smaller end value, so ``least^2 >= need2`` proves the segment
        keeps ``within``. A point's distance is the nearest of the occupied cells around it
        (:func:`~mpa_planner.core.grid.near_cell_distance`, exact up to the reach searched):
        None when that reach would pass NEAR_CELLS_MAX cells.
        """
        res = self.grid.resolution
        p = _starts(p, qs)
        d = qs - p
        lengths = np.hypot(d[:, 0], d[:, 1])
        ns = np.ceil(lengths / (0.25 * res)).astype(np.intp) + 1
        need2 = within * within + np.square(0.5 * lengths / np.maximum(ns - 1, 1))
        reach = int(np.ceil(np.sqrt(float(need2.max())) / res))
        if reach > NEAR_CELLS_MAX:
            return None
        starts = np.concatenate([[0], np.cumsum(ns)[:-1]])
        seg = np.repeat(np.arange(len(qs)), ns)
        t = (np.arange(ns.sum()) - starts[seg]) * (1.0 / np.maximum(ns - 1, 1))[seg]
        t[starts + ns - 1] = 1.0
        g = self.grid
        x = (p[seg, 0] + t * d[seg, 0] - g.origin[0]) / res
        y = (p[seg, 1] + t * d[seg, 1] - g.origin[1]) / res
        dist = near_cell_distance(g.occupied, x, y, reach, g.padded_occupied(reach)) * res
        return np.minimum.reduceat(dist, starts), need2

    def clearance(self, p: np.ndarray, q: np.ndarray, within: float) -> float:
        """
        Signed clearance of segment ``p -> q`` (each ``(2,)``).

        Exact when below ``within``, or (with a map) some value below ``within`` when it is; else
        some value >= ``within``.
        """
        squares_done = None
        if self.grid is not None and len(self.squares):
            lo, hi = (float(v[0]) for v in self._lattice(p, q[None, :]))
            if hi < within:
                return hi
            if lo >= within:
                squares_done = lo
            elif self._cells and within > 0:
                near = self._cell_nearest(p, q[None, :], within)
                if near is not None and near[0][0] < within:
                    return float(near[0][0])  # a point of the segment that near a cell
                if near is not None and near[0][0] ** 2 >= near[1][0]:
                    squares_done = within
        length = float(np.hypot(*(q - p)))
        step = max(length / 64.0, 1e-9)
        n = int(np.ceil(length / step)) + 1
        t = np.linspace(0.0, 1.0, n)
        pts = p[None, :] + t[:, None] * (q - p)[None, :]
        half = 0.5 * length / max(n - 1, 1)
        a, b = complex(*p), complex(*q)
        best = np.inf if squares_done is None else squares_done
        for tree, arr, outer, square in (
            (self._ct, self.circles, self._c_out, False),
            (self._st, self.squares, self._s_out, True),
        ):
            if tree is None or (square and squares_done is not None):
                continue
            lists = tree.query_ball_point(pts, max(within, 0.0) + outer + half)
            idx = np.unique(np.fromiter((j for lst in lists for j in lst), dtype=np.intp))
            if not len(idx):
                continue
            c = arr[idx, 0] + 1j * arr[idx, 1]
            if square:
                d = segment_box_distances(a - c, b - c, arr[idx, 2])
            else:
                d = segment_distances(a, b, c)[0] - arr[idx, 2]
            best = min(best, float(d.min()))
        return best


def _starts(p, qs) -> np.ndarray:
    """Return the segments' starts ``(K, 2)``: ``p`` ``(2,)`` repeated, or ``p`` ``(K, 2)``."""
    p = np.asarray(p, float)
    return np.broadcast_to(p, qs.shape) if p.ndim == 1 else p


def disconnected_on_cells(scene) -> Route | None:
    """
    Return the unreachable Route when start and goal lie in different free parts of the map.

    A test before any distance field (milliseconds on a new map): at every margin no path joins
    cells of two 8-connected components of the free cells (circles only take space away). None
    when it cannot tell: no map, bounds beyond the map (free space around it), or an end in an
    occupied cell (on its edge).
    """
    grid = scene.grid
    if grid is None:
        return None
    (x0, x1), (y0, y1) = scene.bounds
    (g0, g1), (h0, h1) = grid.bounds
    if x0 < g0 or x1 > g1 or y0 < h0 or y1 > h1:
        return None
    a, b = grid.cell_of(*scene.start), grid.cell_of(*scene.goal)
    if grid.occupied[a] or grid.occupied[b]:
        return None
    labels = grid.free_components()
    if labels[a] == labels[b]:
        return None
    return Route(np.zeros((0, 2)), np.inf, RouteStatus.UNREACHABLE,
                 "no path exists at any margin: start and goal are in parts of the map that no "
                 "free cells join", RouteMethod.GRID)


def find_route(scene, margin: float, cost_weight: float = 0.0, expired=None) -> Route:
    """
    Return a collision-free route at ``margin`` from start to goal, or why there is none.

    ``cost_weight > 0`` (with ``scene.costs``): the route is cheapest by ``integral of (1 +
    cost_weight f^2) ds`` (``f^2`` the CostField's integrand, ``f^power``) on the grid instead of
    shortest, and a shortcut is taken only when it costs no more than the steps it replaces.
    ``expired``: a clock (``() -> bool``); on a grid, once it says so the line-of-sight shortcuts
    stop and the rest of the chain of cells is the route (still keeping the margin).
    """
    circles = scene.obstacle_array
    if cost_weight > 0 and scene.costs is not None:
        return _GridRoute(scene, margin, cost_weight).solve(expired)
    if scene.grid is None and len(circles) <= EXACT_ROUTE_MAX_CIRCLES:
        sp = shortest_path(scene, margin=margin)
        if sp.reachable:
            return Route(
                sp.path, sp.length, RouteStatus.OK, "", RouteMethod.TANGENT_GRAPH,
                TANGENT_TURN_TOLERANCE * sp.length
            )
        return Route(
            np.zeros((0, 2)),
            np.inf,
            RouteStatus.UNREACHABLE,
            f"no path exists at margin {margin:g}: start and goal are not connected in the free "
            "space among the obstacles inflated by it",
            RouteMethod.TANGENT_GRAPH,
        )
    return _GridRoute(scene, margin).solve(expired)


def prepare_routes(grid: OccupancyMap, margin: float, costs=None,
                   cost_weight: float = 0.0) -> None:
    """
    Build what grid routes on ``grid`` at ``margin`` need, ahead of the first query.

    The traversable cells, their components and the graph of the blocks of every large component
    (with ``costs`` and ``cost_weight > 0``, the cells' costs and blocks weighed by them): kept
    on the map (and the CostField) as a query would keep them, so that a plan on a costmap that
    just arrived does not pay for them (the node calls it on its input thread).
    """
    margin = max(float(margin), MIN_SQUARE_CLEARANCE * grid.resolution)
    grid.require_reach(margin)
    clr = grid.centre_clearance()
    free = grid.per_margin(margin, lambda: _FreeCells(clr >= margin, grid.resolution,
                                                      grid.prior_per_margin(margin)))
    big = np.flatnonzero(free.sizes > COARSE_ABOVE_CELLS)
    big = big[big > 0]
    if cost_weight > 0 and costs is not None:
        cell_cost = costs.step_costs(grid, cost_weight)
        for label in big:
            blocks = free.cost_blocks(int(label), costs, float(cost_weight), cell_cost)
            blocks.graph.cells_graph()
    else:
        for label in big:
            free.blocks(int(label)).graph.cells_graph()
    free.forget_prior()  # (built: the map before is not needed any more)


class _GridRoute:
    """One grid route query (see the module docstring)."""

    def __init__(self, scene, margin: float, cost_weight: float = 0.0):
        self.scene, self.asked = scene, float(margin)
        self.cost_weight = float(cost_weight) if scene.costs is not None else 0.0
        self.circles, self.squares = scene.obstacle_array, scene.square_array
        grid = scene.grid
        if grid is None:  # raster of a circle scene
            (x0, x1), (y0, y1) = scene.bounds
            res = max(x1 - x0, y1 - y0) / RASTER_CELLS
            h, w = int(np.ceil((y1 - y0) / res)), int(np.ceil((x1 - x0) / res))
            grid = OccupancyMap(np.zeros((h, w), dtype=bool), res, (x0, y0))
        self.grid = grid
        # the distance to a square is 0 inside it too: at margin 0 a route must keep a hair off
        self.margin = max(self.asked, MIN_SQUARE_CLEARANCE * grid.resolution)
        grid.require_reach(self.margin)
        if len(self.circles):
            clr = np.minimum(
                grid.centre_clearance(), self._circle_clearance(grid, self.circles, self.margin)
            )
            self.free = _FreeCells(clr >= self.margin, grid.resolution)
        else:  # the map alone: the same for every route at this margin
            clr = grid.centre_clearance()
            self.free = grid.per_margin(self.margin, lambda: _FreeCells(
                clr >= self.margin, grid.resolution, grid.prior_per_margin(self.margin)))
        self.clearance = clr
        self.traversable = self.free.traversable
        self.checker = SegmentChecker(self.circles, self.squares, scene.grid)
        self.cell_cost = None  # (H, W) 1 + w f at the cell centres (cost-aware routes)
        if self.cost_weight > 0:
            self.cell_cost = scene.costs.step_costs(grid, self.cost_weight)

    @staticmethod
    def _circle_clearance(grid, circles, margin):
        """Return the centre-to-circle clearance of the cells near the circles (+ ``margin``)."""
        out = np.full((grid.height, grid.width), np.inf)
        res = grid.resolution
        own, ci, cj = disc_box_cells(
            circles[:, 0],
            circles[:, 1],
            circles[:, 2] + margin + res,
            grid.origin[0],
            grid.origin[1],
            res,
            grid.width,
            grid.height,
        )
        cx = grid.origin[0] + (ci + 0.5) * res
        cy = grid.origin[1] + (cj + 0.5) * res
        d = np.hypot(cx - circles[own, 0], cy - circles[own, 1]) - circles[own, 2]
        np.minimum.at(out, (cj, ci), d)
        return out

    def _joins(self, point) -> tuple[np.ndarray, np.ndarray]:
        """Return the traversable cells near ``point`` that it sees and their distances."""
        g = self.grid
        i, j = g.cell_of(*point)
        r = JOIN_RADIUS_CELLS
        rows, cols = np.mgrid[
            max(0, i - r):min(g.height, i + r + 1), max(0, j - r):min(g.width, j + r + 1)
        ]
        rows, cols = rows.ravel(), cols.ravel()
        ok = self.traversable[rows, cols]
        rows, cols = rows[ok], cols[ok]
        centres = g.cell_centres(rows, cols)
        dist = np.hypot(*(centres - np.asarray(point)).T)
        order = np.argsort(dist)
        keep = []
        p = np.asarray(point, dtype=float)
        for k in order:
            if self.checker.clearance(p, centres[k], self.margin) >= self.margin:
                keep.append(k)
                if len(keep) >= 4:
                    break
        keep = np.array(keep, dtype=int)
        return rows[keep] * g.width + cols[keep], dist[keep]

    def _unreachable(self, why: str) -> Route:
        return Route(
            np.zeros((0, 2)),
            np.inf,
            RouteStatus.UNREACHABLE,
            f"no path exists at margin {self.asked:g}: {why}",
            RouteMethod.GRID,
        )

    def solve(self, expired=None) -> Route:
        g, scene = self.grid, self.scene
        start, goal = np.asarray(scene.start, float), np.asarray(scene.goal, float)
        direct = self.checker.clearance(start, goal, self.margin)
        if direct >= self.margin and self.cost_weight == 0:
            path = np.vstack([start, goal])
            return Route(
                path,
                float(np.hypot(*(goal - start))),
                RouteStatus.OK,
                "",
                RouteMethod.GRID,
                GRID_TURN_TOLERANCE * g.resolution,
                g.resolution,
            )
        s_idx, s_d = self._joins(start)
        g_idx, g_d = self._joins(goal)
        if not len(s_idx) or not len(g_idx):
            which = "start" if not len(s_idx) else "goal"
            return self._unreachable(
                f"the {which} sees no cell of the free space at "
                f"{g.resolution:g} m resolution that keeps the margin"
            )
        labels = self.free.labels
        common = np.intersect1d(labels.ravel()[s_idx], labels.ravel()[g_idx])
        if not len(common):
            return self._unreachable(
                "start and goal are not connected in the free space inflated by it "
                f"(map cells at {g.resolution:g} m)"
            )
        label = int(common[0])
        cells = None
        if self.free.sizes[label] > COARSE_ABOVE_CELLS:
            box, offset = self._corridor(label, s_idx, g_idx)
            if box is not None:
                cells = self._dijkstra(box, s_idx, s_d, g_idx, g_d, offset)
        if cells is None:  # small, or the corridor was cut
            cells = self._dijkstra(labels == label, s_idx, s_d, g_idx, g_d)
        rows, cols = safe_steps(g, self.clearance, self.checker, self.margin,
                                *np.divmod(cells, g.width))
        pts = np.vstack([start, g.cell_centres(rows, cols), goal])
        path = shortcut(pts, self.checker, self.margin, self.scene.costs, self.cost_weight,
                        g.resolution, expired)
        length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        turns = COST_TURN_TOLERANCE if self.cost_weight > 0 else GRID_TURN_TOLERANCE
        return Route(path, length, RouteStatus.OK, "", RouteMethod.GRID, turns * g.resolution,
                     g.resolution, chain=pts)

    def _corridor(self, label: int, s_idx, g_idx):
        """
        Return the cells of component ``label`` near a shortest route over its blocks.

        ``(box, offset)``: the cells ``(h, w)`` bool of the box at ``offset`` (row, column) that
        holds them, or ``(None, None)`` when the blocks do not connect start and goal (see
        :class:`_Blocks`).
        """
        h, w = self.traversable.shape
        if self.cell_cost is None:
            blocks = self.free.blocks(label)
        else:  # the blocks' route by cost too (their mean cell cost)
            blocks = self.free.cost_blocks(label, self.scene.costs, self.cost_weight,
                                           self.cell_cost)
        f, (hb, wb) = blocks.f, blocks.shape
        src = np.unique((np.column_stack(np.divmod(s_idx, w)) // f) @ [wb, 1])
        dst = np.unique((np.column_stack(np.divmod(g_idx, w)) // f) @ [wb, 1])
        chain = blocks.graph.shortest(src, np.zeros(len(src)), dst, np.zeros(len(dst)))
        if chain is None:
            return None, None
        on = np.zeros((hb, wb), dtype=bool)
        on.ravel()[chain] = True
        on = ndimage.binary_dilation(
            on, structure=np.ones((3, 3), bool), iterations=CORRIDOR_BLOCKS
        )
        rows, cols = np.flatnonzero(on.any(axis=1)), np.flatnonzero(on.any(axis=0))
        b0, b1, a0, a1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        r0, c0 = b0 * f, a0 * f
        r1, c1 = min(b1 * f, h), min(a1 * f, w)
        near = np.repeat(np.repeat(on[b0:b1, a0:a1], f, axis=0), f, axis=1)[:r1 - r0, :c1 - c0]
        return near & (self.free.labels[r0:r1, c0:c1] == label), (r0, c0)

    def _dijkstra(self, allowed, s_idx, s_d, g_idx, g_d, offset=(0, 0)) -> np.ndarray | None:
        """
        Return the shortest chain of ``allowed`` cells from a start join to a goal join.

        ``allowed``: the grid's cells, or a box of them at ``offset`` (row, column). Flat cell
        indices of the grid, or None when they are not connected there.
        """
        graph = _GridGraph(allowed, self.grid.resolution, offset=offset,
                           full_width=self.grid.width, cell_cost=self.cell_cost)
        return graph.shortest(s_idx, s_d, g_idx, g_d)


class _FreeCells:
    """
    The traversable cells ``(H, W)`` of a grid at one margin and their 4-connected components.

    ``labels`` ``(H, W)`` (0: not traversable), ``sizes`` cells per label; the blocks of a large
    component (:meth:`blocks`) are made when first asked for and kept. ``prior``: those of the
    map before (a costmap's last cycle) at the same margin: where few cells changed, the labels
    and then the blocks are patched from its (:mod:`~.cell_update`) instead of built whole.
    """

    def __init__(self, traversable: np.ndarray, res: float, prior: "_FreeCells | None" = None):
        self.traversable, self.res = traversable, res
        self._blocks: dict = {}
        self._cost_blocks: dict = {}  # (label, weight) -> (the CostField, its cell costs, blocks)
        self._prior = None  # (the cells before, the box where they differ) while blocks may follow
        if prior is not None and "labels" in prior.__dict__:
            self._follow(prior)

    def _follow(self, prior: "_FreeCells") -> None:
        """Take ``prior``'s labels where they hold (patched in the box of the changed cells)."""
        prior._prior = None  # (one map before is kept, not a chain of them)
        box = changed_box(self.traversable, prior.traversable, grow=1)
        if box is None:
            self.__dict__["labels"], self.__dict__["sizes"] = prior.labels, prior.sizes
        else:
            got = relabel(prior.labels, prior.sizes, self.traversable, box)
            if got is None:  # components may have joined or split: built whole, numbered anew
                return
            self.__dict__["labels"], self.__dict__["sizes"] = got
        self._prior = (prior, box)

    def forget_prior(self) -> None:
        """Drop the cells before (their blocks are patched from only until this is called)."""
        self._prior = None

    @cached_property
    def labels(self) -> np.ndarray:
        return ndimage.label(self.traversable)[0]

    @cached_property
    def sizes(self) -> np.ndarray:
        return np.bincount(self.labels.ravel())

    def blocks(self, label: int) -> "_Blocks":
        got = self._blocks.get(label)
        if got is None:
            before, prior = None, self._prior  # (read once: another thread may drop it)
            if prior is not None and prior[0]._blocks.get(label) is not None:
                before = (prior[0]._blocks[label], prior[1])
            if before is not None and before[1] is None:  # the same cells: the same blocks
                got = before[0]
            else:
                got = _Blocks(self.labels == label, self.res, prior=before)
            self._blocks[label] = got
        return got

    @property
    def cost_blocks_kept(self) -> int:
        """How many blocks weighed by costs are kept (see :meth:`cost_blocks`)."""
        return len(self._cost_blocks)

    def cost_blocks(self, label: int, costs, weight: float, cell_cost: np.ndarray) -> "_Blocks":
        """
        Return the blocks of ``label`` weighed by ``costs`` at ``weight`` (kept, a few).

        ``cell_cost`` ``(H, W)``: ``costs``' step costs on the grid's cells at ``weight``.
        """
        key = (label, weight)
        got = self._cost_blocks.get(key)
        if got is None or got[0] is not costs:
            if len(self._cost_blocks) >= 4:
                self._cost_blocks.pop(next(iter(self._cost_blocks)))
            before = self._prior_cost_blocks(key, cell_cost)
            if before is not None and before[1] is None:  # the same cells and costs
                blocks = before[0]
            else:
                blocks = _Blocks(self.labels == label, self.res, cell_cost, prior=before)
            got = self._cost_blocks[key] = (costs, cell_cost, blocks)
        return got[2]

    def _prior_cost_blocks(self, key, cell_cost):
        """
        Return ``(blocks, box)`` of the cells before to patch ``key``'s from, or None.

        ``box`` None: the same cells and costs.
        """
        prior = self._prior  # (read once: another thread may drop it)
        kept = None if prior is None else prior[0]._cost_blocks.get(key)
        if kept is None:
            return None
        _, before, blocks = kept
        box = prior[1]
        if before.shape != cell_cost.shape:
            return None
        moved = changed_box(cell_cost, before)
        boxes = [b for b in (box, moved) if b is not None]
        if not boxes:
            return blocks, None
        return blocks, (min(b[0] for b in boxes), max(b[1] for b in boxes),
                        min(b[2] for b in boxes), max(b[3] for b in boxes))


class _Blocks:
    """
    The coarse graph of a component ``comp`` ``(H, W)``: blocks of ``f x f`` cells.

    A block is open when it holds a cell of ``comp``; two blocks side by side are joined when two
    of their cells facing each other across the shared edge are in ``comp`` (diagonal steps when
    both side steps are joined). Blocks may join cells that are not joined inside them, so the
    fine search falls back to the whole component when the corridor does not connect.
    ``prior``: ``(blocks, box)``, the blocks of a component that differs from ``comp`` (and
    whose ``cell_cost`` differs) only in the cells ``box`` (r0, r1, c0, c1): patched from them
    there (:func:`~.cell_update.patch_block_arrays`) when their side ``f`` is the same.
    """

    def __init__(self, comp: np.ndarray, res: float, cell_cost=None, prior=None):
        f = self.f = _block_side(int(np.count_nonzero(comp)))
        region = None
        if prior is not None and prior[0].f == f and prior[0].arrays[0].shape == (
                -(-comp.shape[0] // f), -(-comp.shape[1] // f)):
            self.arrays, region = patch_block_arrays(prior[0].arrays, comp, f, prior[1],
                                                     cell_cost)
        else:
            self.arrays = block_arrays(comp, f, cell_cost)
        n, right, up, block_cost = self.arrays  # (cells per block, edges, mean cell cost)
        self.shape = n.shape
        self.graph = _GridGraph(n > 0, f * res, right=right, up=up, cell_cost=block_cost)
        if region is not None:  # its steps too, where they may differ
            self.graph.follow(prior[0].graph, region)


def _block_side(cells: int) -> int:
    """Return the side (cells) of the blocks of a component of ``cells`` cells."""
    return max(2, int(np.ceil(np.sqrt(cells / COARSE_TARGET_CELLS))))


#: a search over the cells' graph is first bounded to LIMIT_FIRST times the straight distance
#: between its ends (at least LIMIT_CELLS cells), then LIMIT_GROWTH times more each time no target
#: is reached: routes in buildings are 1.1-1.4 times the straight distance; the work of the bounded
#: searches together is at most ~4 times that of the last one's area
LIMIT_FIRST, LIMIT_GROWTH, LIMIT_CELLS = 1.4, 1.5, 16


class _GridGraph:
    """
    The 8-connected graph of the ``allowed`` cells ``(H, W)`` of side ``res``.

    Diagonal steps only where both side steps exist. ``right`` ``(H, W - 1)`` / ``up`` ``(H - 1,
    W)`` optionally restrict the side steps. ``allowed`` may be a box of a larger grid:
    ``offset`` (row, column) of the box in it and ``full_width`` its columns, which the flat
    cell indices in and out refer to.
    """

    def __init__(self, allowed: np.ndarray, res: float, right=None, up=None, offset=(0, 0),
                 full_width=None, cell_cost=None):
        self.res = res
        self.full_width = allowed.shape[1] if full_width is None else full_width
        # the graph lives on the bounding box of the allowed cells (a corridor across a big map
        # is a small part of it)
        rows, cols = np.flatnonzero(allowed.any(axis=1)), np.flatnonzero(allowed.any(axis=0))
        if len(rows):
            r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        else:
            r0 = r1 = c0 = c1 = 0
        self.offset = (int(offset[0] + r0), int(offset[1] + c0))
        allowed = allowed[r0:r1, c0:c1]
        self.allowed = allowed
        # a step's weight: its length times the mean of its end cells' costs (1 + w f)
        self.cell_cost = None
        if cell_cost is not None:
            o0, o1 = self.offset
            self.cell_cost = cell_cost[o0:o0 + allowed.shape[0], o1:o1 + allowed.shape[1]].ravel()
        #: the largest step weight per metre (a chain weighs at most nodes x longest step x it)
        self.cost_scale = (float(self.cell_cost.max()) if self.cell_cost is not None
                           and self.cell_cost.size else 1.0)
        self.right = allowed[:, :-1] & allowed[:, 1:]
        if right is not None:
            self.right &= right[r0:r1, c0:c1 - 1]
        self.up = allowed[:-1, :] & allowed[1:, :]
        if up is not None:
            self.up &= up[r0:r1 - 1, c0:c1]
        self.nodes = np.flatnonzero(allowed.ravel())
        self.local = np.full(allowed.size, -1, dtype=np.int64)
        self.local[self.nodes] = np.arange(len(self.nodes))
        self._cells_csr = None

    def _steps(self):
        """
        Return the kinds of step between cells: ``(mask, di, dj, shift, length)`` each.

        16-connected, so that routes are at most ~2.7 % longer than any-angle ones: a step
        from cell ``(i, j + shift)`` to ``(i + di, j + shift + dj)`` exists where ``mask[i, j]``,
        that is where the side steps through every cell its segment crosses do.
        """
        res, right, up = self.res, self.right, self.up
        sq = right[:-1, :] & up[:, 1:] & up[:, :-1] & right[1:, :]  # (H-1, W-1) open squares
        knight_r = right[:-1, :-1] & up[:, 1:-1] & right[1:, 1:]  # (i,j)->(i+1,j+2)
        knight_l = right[:-1, 1:] & up[:, 1:-1] & right[1:, :-1]  # (i,j+2)->(i+1,j)
        knight_u = up[:-1, :-1] & right[1:-1, :] & up[1:, 1:]  # (i,j)->(i+2,j+1)
        knight_v = up[:-1, 1:] & right[1:-1, :] & up[1:, :-1]  # (i,j+1)->(i+2,j)
        d1, d5 = res * np.sqrt(2.0), res * np.sqrt(5.0)
        return (
            (right, 0, 1, 0, res),
            (up, 1, 0, 0, res),
            (sq, 1, 1, 0, d1),
            (sq, 1, -1, 1, d1),  # diagonals of a square
            (knight_r, 1, 2, 0, d5),
            (knight_l, 1, -2, 2, d5),
            (knight_u, 2, 1, 0, d5),
            (knight_v, 2, -1, 1, d5),
        )

    def _csr(self, sources=None, s_d=None) -> csr_matrix:
        """
        Return the steps between the nodes both ways as a directed graph of compressed rows.

        ``(n, n)`` over the node numbers; with ``sources`` (node numbers) ``(n + 1, n + 1)``,
        whose last node steps to ``sources`` at distances ``s_d`` (one way only). Written row
        by row (:meth:`_row_steps`): no sort (scipy's conversion from coordinates sorts, and was
        3/4 of a route's time on a Nav2 costmap), and memory of one index and one weight per step.
        """
        n = len(self.nodes)
        counts, indices, data = self._row_steps(slice(None))
        extra = 0 if sources is None else len(sources)
        rows = n + (sources is not None)
        indptr = np.zeros(rows + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:n + 1])
        indptr[n + 1:] = indptr[n] + extra
        if extra:
            indices = np.concatenate([indices, np.asarray(sources, np.int32)])
            data = np.concatenate([data, np.maximum(s_d, 1e-12)])  # an explicit 0: no step
        return csr_matrix((data, indices, indptr), shape=(rows, rows))

    def _row_steps(self, which):
        """
        Return ``(counts, indices, data)``: the steps of nodes ``which`` (node numbers, sorted).

        Their rows of the compressed graph: steps per node, and each step's end node and weight,
        row after row, each node's steps in a fixed order of directions.
        """
        nodes, local = self.nodes[which], self.local
        h, w = self.allowed.shape
        ways = []  # (which nodes take it, offset of the flat box index, length)
        there = np.empty((h, w), dtype=bool)  # (one buffer for every direction)
        for mask, di, dj, shift, length in self._steps():
            mh, mw = mask.shape
            there[:] = False
            there[:mh, shift:shift + mw] = mask
            ways.append((there.ravel()[nodes], di * w + dj, length))
            there[:] = False
            there[di:di + mh, shift + dj:shift + dj + mw] = mask
            ways.append((there.ravel()[nodes], -(di * w + dj), length))
        counts = np.zeros(len(nodes), dtype=np.int64)
        for takes, _, _ in ways:
            counts += takes
        at = np.zeros(len(nodes), dtype=np.int64)  # where each node's next step goes
        np.cumsum(counts[:-1], out=at[1:])
        nnz = int(counts.sum())
        indices = np.empty(nnz, dtype=np.int32)
        data = np.empty(nnz)
        for takes, offset, length in ways:
            idx = np.flatnonzero(takes)
            a = nodes[idx]
            b = a + offset
            put = at[idx]
            indices[put] = local[b]
            if self.cell_cost is None:
                data[put] = length
            else:  # its length times the mean of its end cells' costs
                data[put] = length * 0.5 * (self.cell_cost[a] + self.cell_cost[b])
            at[idx] += 1
        return counts, indices, data

    def follow(self, prior: "_GridGraph", region) -> None:
        """
        Take the graph of the cells ``prior`` (the same box) patched where they may differ.

        ``region`` ``(r0, r1, c0, c1)``: the cells (of the full grid) outside which cells, steps
        and costs are the same as ``prior``'s. The rows of the nodes within two cells of it (the
        longest step) are written anew (:meth:`_row_steps`), the others copied with their ends
        renumbered. Nothing is taken when the boxes differ or ``prior`` has no graph built.
        """
        graph = prior._cells_csr
        same_box = prior.offset == self.offset and prior.allowed.shape == self.allowed.shape
        if graph is None or not same_box:
            return
        h, w = self.allowed.shape
        o0, o1 = self.offset
        r0, r1 = max(region[0] - o0 - 2, 0), min(region[1] - o0 + 2, h)
        c0, c1 = max(region[2] - o1 - 2, 0), min(region[3] - o1 + 2, w)
        if r0 >= r1 or c0 >= c1:
            self._cells_csr = graph
            return
        starts = np.arange(r0, r1) * w  # the runs of nodes of each row of the rectangle
        edges = np.column_stack([starts + c0, starts + c1]).ravel()
        old = np.searchsorted(prior.nodes, edges)  # [run starts, run ends] interleaved
        new = np.searchsorted(self.nodes, edges)
        dirty = np.concatenate([np.arange(a, b) for a, b in new.reshape(-1, 2)])
        counts, indices, data = self._row_steps(dirty)
        renumber = self.local[prior.nodes]  # an old node's new number (-1: gone)
        ptr0 = graph.indptr
        run_ends = np.cumsum(np.diff(new.reshape(-1, 2), axis=1).ravel())
        sub_ptr = np.concatenate([[0], np.cumsum(counts)])
        pieces_i, pieces_d = [], []
        prev_old, prev_run = 0, 0
        for k in range(r1 - r0):
            a, b = old[2 * k], old[2 * k + 1]
            pieces_i.append(renumber[graph.indices[ptr0[prev_old]:ptr0[a]]].astype(np.int32))
            pieces_d.append(graph.data[ptr0[prev_old]:ptr0[a]])
            e0, e1 = sub_ptr[prev_run], sub_ptr[run_ends[k]]
            pieces_i.append(indices[e0:e1])
            pieces_d.append(data[e0:e1])
            prev_old, prev_run = b, run_ends[k]
        pieces_i.append(renumber[graph.indices[ptr0[prev_old]:]].astype(np.int32))
        pieces_d.append(graph.data[ptr0[prev_old]:])
        n = len(self.nodes)
        row_counts = np.empty(n, dtype=np.int64)
        clean = np.ones(n, dtype=bool)
        clean[dirty] = False
        old_clean = np.ones(len(prior.nodes), dtype=bool)
        old_clean[np.concatenate([np.arange(a, b) for a, b in old.reshape(-1, 2)])] = False
        row_counts[clean] = np.diff(ptr0)[:len(prior.nodes)][old_clean]
        row_counts[dirty] = counts
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(row_counts, out=indptr[1:])
        self._cells_csr = csr_matrix((np.concatenate(pieces_d), np.concatenate(pieces_i), indptr),
                                     shape=(n, n))

    def cells_graph(self) -> csr_matrix:
        """Return the graph of the steps between the nodes (:meth:`_csr`), made once and kept."""
        if self._cells_csr is None:
            self._cells_csr = self._csr()
        return self._cells_csr

    def shortest(self, s_idx, s_d, g_idx, g_d) -> np.ndarray | None:
        """
        Return the cells (flat indices) of a shortest chain from sources to targets, or None.

        Sources ``s_idx`` joined at distances ``s_d``, targets ``g_idx`` at ``g_d``. When every
        join distance is 0 (the coarse graph) the graph of the cells alone is searched, and kept
        for the next search; else it is built with one more node, joined to the sources.
        """
        if not self.allowed.size:
            return None
        nodes, local = self.nodes, self.local
        s_idx, s_ok = self._to_box(s_idx)
        g_idx, g_ok = self._to_box(g_idx)
        s_ok[s_ok] = local[s_idx[s_ok]] >= 0
        g_ok[g_ok] = local[g_idx[g_ok]] >= 0
        if not s_ok.any() or not g_ok.any():
            return None
        sources, targets = local[s_idx[s_ok]], local[g_idx[g_ok]]
        s_d, g_d = np.asarray(s_d, float)[s_ok], np.asarray(g_d, float)[g_ok]
        n = len(nodes)
        if not s_d.any():
            graph, start = self.cells_graph(), sources
        else:
            graph, start = self._csr(sources, s_d), n
        # searched within a distance first (LIMIT_FIRST times the ends' straight distance, then
        # LIMIT_GROWTH times more until a target is reached): scipy's search has no early exit,
        # and its time is one stretch under the interpreter's lock; within ``limit`` its
        # distances are exact, so a target whose distance plus join is within it is the best
        w = self.allowed.shape[1]
        ps, pt = (np.column_stack(np.divmod(nodes[v], w)) * self.res for v in (sources, targets))
        spread = np.ptp(ps, axis=0).sum() + np.ptp(pt, axis=0).sum()
        gap = np.hypot(*(ps.mean(axis=0) - pt.mean(axis=0))) - spread
        limit = max(LIMIT_FIRST * gap, LIMIT_CELLS * self.res)
        longest = self.res * n * np.sqrt(5.0) * self.cost_scale + s_d.max() + g_d.max()
        while True:
            bounded = limit < longest
            dist, pred, _ = dijkstra(graph, directed=True, indices=start,
                                     return_predecessors=True, min_only=True,
                                     limit=limit if bounded else np.inf)
            total = dist[targets] + g_d
            j = int(np.argmin(total))
            if total[j] <= limit or (not bounded and np.isfinite(total[j])):
                break
            if not bounded:
                return None
            limit *= LIMIT_GROWTH
        chain = [int(targets[j])]
        while pred[chain[-1]] >= 0:
            chain.append(pred[chain[-1]])
        if chain[-1] == n:  # the sources' node
            chain.pop()
        r, c = np.divmod(nodes[np.array(chain[::-1], dtype=np.int64)], w)
        return (r + self.offset[0]) * self.full_width + c + self.offset[1]

    def _to_box(self, idx):
        """Return flat indices of the full grid as indices of the box, and which lie in it."""
        r, c = np.divmod(np.asarray(idx, dtype=np.int64), self.full_width)
        r, c = r - self.offset[0], c - self.offset[1]
        h, w = self.allowed.shape
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        return np.where(inside, r * w + c, 0), inside
