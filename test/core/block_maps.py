"""A small map of random blocks with a route across it (shared by tests)."""

import numpy as np

from mpa_planner.core.grid import scene_from_grid

#: the map's cells (m)
RES = 0.1


def random_blocks(seed):
    """Return a 60 x 60-cell map of random blocks, start and goal in opposite corners."""
    rng = np.random.default_rng(seed)
    data = np.zeros((60, 60), dtype=np.int8)
    for _ in range(25):
        r, c = rng.integers(0, 56, 2)
        h, w = rng.integers(1, 5, 2)
        data[r:r + h, c:c + w] = 100
    data[:6, :6] = data[-6:, -6:] = 0
    return scene_from_grid(data, RES, start=(0.25, 0.25), goal=(5.75, 5.75))
