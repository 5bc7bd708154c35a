"""
Synthetic occupancy maps for tests, benchmarks and demos (values 0 free, 100 occupied).

Each returns ``(data (H, W) int8, resolution m)``, row 0 at the bottom, as
:func:`~mpa_planner.core.grid.scene_from_grid` takes it. Every draw comes from
``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rooms", "maze", "warehouse", "forest", "MAPS"]

OCCUPIED = 100


def rooms(seed: int = 0, n_rooms: int = 32, room: int = 16, door_max: int = 3):
    """
    ``n_rooms x n_rooms`` rooms of ``room`` cells with 1-cell walls.

    Every inner wall between two rooms has a door of 1..``door_max`` cells at a random place (512 x
    512 cells by default, 1 m).
    """
    rng = np.random.default_rng(seed)
    n = n_rooms * room
    g = np.zeros((n, n), dtype=np.int8)
    g[::room, :] = OCCUPIED
    g[:, ::room] = OCCUPIED
    g[-1, :] = g[:, -1] = OCCUPIED
    for a in range(n_rooms):
        for b in range(1, n_rooms):
            for horizontal in (True, False):
                width = int(rng.integers(1, door_max + 1))
                lo = a * room + int(rng.integers(1, room - width))
                if horizontal:  # a door in the wall row b * room
                    g[b * room, lo:lo + width] = 0
                else:
                    g[lo:lo + width, b * room] = 0
    return g, 1.0


def maze(seed: int = 0, rows: int = 16, cols: int = 20, corridor: int = 3):
    """
    Make a perfect, depth-first labyrinth of ``rows x cols`` passages ``corridor`` cells wide.

    1-cell walls: ``(corridor + 1) * rows + 1`` by ``(corridor + 1) * cols + 1`` cells (65 x 81),
    1 m.
    """
    rng = np.random.default_rng(seed)
    p = corridor + 1
    g = np.full((rows * p + 1, cols * p + 1), OCCUPIED, dtype=np.int8)
    seen = np.zeros((rows, cols), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    g[1:p, 1:p] = 0
    while stack:
        r, c = stack[-1]
        nbrs = [
            (r + dr, c + dc)
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= r + dr < rows and 0 <= c + dc < cols and not seen[r + dr, c + dc]
        ]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[int(rng.integers(len(nbrs)))]
        seen[nr, nc] = True
        g[nr * p + 1:nr * p + p, nc * p + 1:nc * p + p] = 0
        r0, r1 = sorted((r, nr))
        c0, c1 = sorted((c, nc))
        g[r0 * p + 1:r1 * p + p, c0 * p + 1:c1 * p + p] = 0  # the wall between them
        stack.append((nr, nc))
    return g, 1.0


def warehouse(seed: int = 0, width: int = 1006, height: int = 1674, resolution: float = 0.03):
    """
    Return a warehouse of ``width x height`` cells at 3 cm.

    Outer walls, racks in long rows with aisles of 1.2-1.8 m, cross aisles, pillars and pallets
    left in the aisles.
    """
    rng = np.random.default_rng(seed)
    g = np.zeros((height, width), dtype=np.int8)
    t = 6  # walls 18 cm
    g[:t], g[-t:], g[:, :t], g[:, -t:] = OCCUPIED, OCCUPIED, OCCUPIED, OCCUPIED
    cell = resolution
    x = int(2.0 / cell)
    while x < width - int(2.0 / cell):
        rack = int(rng.uniform(0.8, 1.2) / cell)
        aisle = int(rng.uniform(1.2, 1.8) / cell)
        y = int(2.0 / cell)
        while y < height - int(2.0 / cell):
            run = int(rng.uniform(8.0, 14.0) / cell)
            g[y:min(y + run, height - int(2.0 / cell)), x:min(x + rack, width - t)] = OCCUPIED
            y += run + int(rng.uniform(1.5, 2.5) / cell)  # a cross aisle
        x += rack + aisle
    for _ in range(60):  # pallets and clutter
        w, h = (rng.uniform(0.3, 1.0, size=2) / cell).astype(int)
        r, c = int(rng.integers(t, height - h - t)), int(rng.integers(t, width - w - t))
        g[r:r + h, c:c + w] = OCCUPIED
    return g, resolution


def forest(seed: int = 0, n: int = 400, trees: int = 300, resolution: float = 0.05):
    """``n x n`` cells at 5 cm with ``trees`` random discs of radius 0.05-0.4 m."""
    rng = np.random.default_rng(seed)
    yy, xx = (np.mgrid[0:n, 0:n] + 0.5) * resolution
    g = np.zeros((n, n), dtype=np.int8)
    size = n * resolution
    for cx, cy, r in zip(
        rng.uniform(0, size, trees), rng.uniform(0, size, trees), rng.uniform(0.05, 0.4, trees)
    ):
        i0, i1 = max(0, int((cy - r) / resolution)), min(n, int((cy + r) / resolution) + 1)
        j0, j1 = max(0, int((cx - r) / resolution)), min(n, int((cx + r) / resolution) + 1)
        sub = (xx[i0:i1, j0:j1] - cx) ** 2 + (yy[i0:i1, j0:j1] - cy) ** 2 <= r * r
        g[i0:i1, j0:j1][sub] = OCCUPIED
    return g, resolution


#: name -> generator
MAPS = {"rooms": rooms, "maze": maze, "warehouse": warehouse, "forest": forest}
