"""
Uniform-grid spatial index of circles, for scenes with many obstacles.

Each obstacle is registered in every cell that its disc, grown by ``pad``,
overlaps. A query point then only needs the obstacles listed in its own
cell: any circle within ``pad`` of the point's disc test is listed there.
Points outside the grid's extent (which covers every grown disc) have no
candidates at all.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ObstacleGrid", "disc_box_cells"]


def disc_box_cells(x, y, r, x0, y0, cell, nx, ny):
    """
    All cells of the bounding squares of discs ``(x, y, r)`` on a grid of ``nx x ny`` cells.

    Returns flat arrays ``(disc index, column, row)``, one entry a (disc, cell) pair; cells
    outside the grid are clipped to its edge.
    """
    i0 = np.clip(np.floor((x - r - x0) / cell).astype(int), 0, nx - 1)
    i1 = np.clip(np.floor((x + r - x0) / cell).astype(int), 0, nx - 1)
    j0 = np.clip(np.floor((y - r - y0) / cell).astype(int), 0, ny - 1)
    j1 = np.clip(np.floor((y + r - y0) / cell).astype(int), 0, ny - 1)
    cnt_x, cnt_y = i1 - i0 + 1, j1 - j0 + 1
    per = cnt_x * cnt_y
    owner = np.repeat(np.arange(len(per)), per)
    local = np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)
    return owner, i0[owner] + local % cnt_x[owner], j0[owner] + local // cnt_x[owner]


class ObstacleGrid:
    """
    Grid over circles ``centres`` ``(K,)`` complex with radii ``(K,)``.

    ``pad``: how far (beyond a radius) a query point may be and still need
    the obstacle. ``cell``: cell edge length (default ``pad``).
    Attributes (CSR): the obstacles of table cell ``c`` are
    ``members[start[c]:start[c] + count[c]]``;
    the table has an empty border one cell wide, where points outside the grid land.
    """

    def __init__(
        self,
        centres: np.ndarray,
        radii: np.ndarray,
        pad: float,
        cell: float | None = None,
        max_cells: int = 1 << 20,
    ):
        centres = np.asarray(centres, dtype=complex)
        radii = np.asarray(radii, dtype=float)
        self.pad = float(pad)
        grow = radii + self.pad
        x0 = float(np.min(centres.real - grow))
        x1 = float(np.max(centres.real + grow))
        y0 = float(np.min(centres.imag - grow))
        y1 = float(np.max(centres.imag + grow))
        cell = float(cell if cell is not None else self.pad)
        while ((x1 - x0) / cell + 1) * ((y1 - y0) / cell + 1) > max_cells:
            cell *= 2.0
        self.cell = cell
        self.x0, self.y0 = x0, y0
        self.inv_cell = 1.0 / cell
        self.nx = int(np.floor((x1 - x0) / cell)) + 1
        self.ny = int(np.floor((y1 - y0) / cell)) + 1
        # every cell of each grown disc's bounding square
        owner, cx, cy = disc_box_cells(
            centres.real, centres.imag, grow, x0, y0, cell, self.nx, self.ny
        )
        # keep only the cells that the grown disc really meets (not its bounding square's corners)
        gx = np.clip(centres.real[owner], x0 + cx * cell, x0 + (cx + 1) * cell)
        gy = np.clip(centres.imag[owner], y0 + cy * cell, y0 + (cy + 1) * cell)
        gx -= centres.real[owner]
        gy -= centres.imag[owner]
        lim = grow[owner] * (1 + 1e-12)
        meets = gx * gx + gy * gy <= lim * lim
        owner, cx, cy = owner[meets], cx[meets], cy[meets]
        # the table has an empty border one cell wide, where points outside the grid land
        self._width = self.nx + 2
        n_table = self._width * (self.ny + 2)
        cells = (cy + 1) * self._width + (cx + 1)
        order = np.argsort(cells)  # the order within a cell does not matter
        cells, owner = cells[order], owner[order]
        counts = np.bincount(cells, minlength=n_table)
        # CSR form: obstacles of cell c are members[start[c]:start[c] + count[c]]
        self.members = owner.astype(np.intp)
        self.count = counts.astype(np.intp)
        self.start = (np.cumsum(counts) - counts).astype(np.intp)
        self.num_obstacles = len(radii)
        self._tx0 = x0 - cell  # origin of the bordered table
        self._ty0 = y0 - cell

    def cells_of(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Return the table cell of each point (off the grid or not finite: a border cell)."""
        u = (x - self._tx0) * self.inv_cell
        np.fmax(u, 0.0, out=u)  # fmax also maps NaN to 0
        np.fmin(u, self.nx + 1.0, out=u)
        v = (y - self._ty0) * self.inv_cell
        np.fmax(v, 0.0, out=v)
        np.fmin(v, self.ny + 1.0, out=v)
        np.floor(v, out=v)
        v *= self._width
        v += np.floor(u, out=u)
        return v.astype(np.intp)

    def pairs(self, x: np.ndarray, y: np.ndarray):
        """
        All (point, obstacle) pairs that share a cell: flat arrays ``(query_index, obstacle)``.

        ``x``, ``y`` are flat ``(P,)``; the pairs list each point's cell members once.
        """
        cells = self.cells_of(x, y)
        cnt = self.count[cells]
        ends = np.cumsum(cnt)
        total = int(ends[-1]) if len(ends) else 0
        base = self.start[cells] - (ends - cnt)  # member index = base + pair index
        qid = np.repeat(np.arange(len(cells)), cnt)
        return qid, self.members[np.repeat(base, cnt) + np.arange(total)]
