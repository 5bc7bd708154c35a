"""The exact clearance of a path to a map's occupied cells, by brute force (shared by tests)."""

import numpy as np

from mpa_planner.core.geometry import segment_box_distances


def cell_clearance(path, grid) -> float:
    """Exact distance of the polyline ``(K, 2)`` to every occupied cell's square of ``grid``."""
    rows, cols = np.nonzero(grid.occupied)
    c = grid.cell_centres(rows, cols)
    c = c[:, 0] + 1j * c[:, 1]
    z = path[:, 0] + 1j * path[:, 1]
    return min(float(segment_box_distances(a - c, b - c, 0.5 * grid.resolution).min())
               for a, b in zip(z[:-1], z[1:]))
