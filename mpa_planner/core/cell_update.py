"""
A map's route structures patched where a few cells changed (a costmap's moving obstacle).

Nav2's obstacle layer changes its costmap every cycle, mostly in a small box. The traversable
cells' 4-connected components and the blocks of the coarse route graph (:mod:`.route`) of the
map before are then patched inside that box instead of built whole. A patch gives exactly what a
whole build gives (components up to their numbering: a component keeps its label, a new one gets
a new label); where it cannot be sure from the box alone (the change may join or split
components) it says None and the caller builds whole.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = ["changed_box", "grown", "relabel", "block_arrays", "patch_block_arrays"]


def changed_box(a: np.ndarray, b: np.ndarray, grow: int = 0):
    """
    Return ``(r0, r1, c0, c1)``: the cells where ``a != b`` ``(H, W)``, grown by ``grow`` cells.

    Rows ``r0..r1-1``, columns ``c0..c1-1``, clipped to the grid; None when they are equal.
    """
    diff = a != b
    rows, cols = np.flatnonzero(diff.any(axis=1)), np.flatnonzero(diff.any(axis=0))
    if not len(rows):
        return None
    box = (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)
    return grown(box, grow, a.shape)


def grown(box, cells: int, shape) -> tuple[int, int, int, int]:
    """Return ``box`` ``(r0, r1, c0, c1)`` grown by ``cells`` each side, clipped to ``shape``."""
    r0, r1, c0, c1 = box
    h, w = shape
    return max(r0 - cells, 0), min(r1 + cells, h), max(c0 - cells, 0), min(c1 + cells, w)


def relabel(prior_labels: np.ndarray, prior_sizes: np.ndarray, traversable: np.ndarray, box):
    """
    Return ``(labels, sizes)`` of the 4-connected components of ``traversable`` ``(H, W)``.

    From ``prior_labels`` ``(H, W)`` (0: not traversable) and ``prior_sizes`` (cells per label,
    label 0 too) of a grid that differs from ``traversable`` only inside ``box`` ``(r0, r1, c0,
    c1)`` grown by at least a cell (so that the box's border cells are the same in both). The
    border cells that touch cells outside the box separate its inside from the rest: if every
    component of the box's new cells meets border cells of at most one old label, and the border
    cells of each old label lie in one of them, no component was joined or split; the box's
    components take the labels of their border cells, those that meet none new labels. Else
    (the change may join or split components) None.
    """
    h, w = traversable.shape
    r0, r1, c0, c1 = box
    sub = traversable[r0:r1, c0:c1]
    local, count = ndimage.label(sub)
    border = np.zeros(sub.shape, dtype=bool)  # box cells with a 4-neighbour outside the box
    if r0 > 0:
        border[0, :] = True
    if r1 < h:
        border[-1, :] = True
    if c0 > 0:
        border[:, 0] = True
    if c1 < w:
        border[:, -1] = True
    border &= sub
    old = prior_labels[r0:r1, c0:c1]
    pairs = np.unique(np.stack([local[border], old[border]]).astype(np.int64), axis=1)
    if (len(np.unique(pairs[0])) != pairs.shape[1]
            or len(np.unique(pairs[1])) != pairs.shape[1]):
        return None  # one of the box's components meets two labels, or a label two components
    mapping = np.zeros(count + 1, dtype=prior_labels.dtype)
    mapping[pairs[0]] = pairs[1]
    islands = np.setdiff1d(np.arange(1, count + 1), pairs[0])
    first = len(prior_sizes)
    mapping[islands] = first + np.arange(len(islands))
    labels = prior_labels.copy()
    new = mapping[local]
    labels[r0:r1, c0:c1] = new
    n = first + len(islands)
    sizes = np.zeros(n, dtype=np.int64)
    sizes[:first] = prior_sizes
    sizes -= np.bincount(old.ravel(), minlength=n)[:n]
    sizes += np.bincount(new.ravel(), minlength=n)
    return labels, sizes


def _block_sums(a: np.ndarray, f: int, dtype, rows=None) -> np.ndarray:
    """
    Return the sums ``(ceil(H / rows), ceil(W / f))`` of ``a`` ``(H, W)`` over rows x f blocks.

    ``rows`` defaults to ``f``; the last blocks may be partial. ``dtype`` bool: whether any cell
    of a block is set. Strided adds, one per row and column of a block.
    """
    rows = f if rows is None else rows
    h, w = a.shape
    cols = np.zeros((h, -(-w // f)), dtype=dtype)
    for j in range(f):
        part = a[:, j::f]
        cols[:, :part.shape[1]] += part
    out = np.zeros((-(-h // rows), cols.shape[1]), dtype=dtype)
    for i in range(rows):
        part = cols[i::rows]
        out[:part.shape[0]] += part
    return out


def block_arrays(comp: np.ndarray, f: int, cell_cost=None):
    """
    Return ``(n, right, up, cost)`` of the ``f x f`` blocks of the cells ``comp`` ``(H, W)``.

    ``n`` ``(hb, wb)`` the cells of ``comp`` per block; ``right`` ``(hb, wb - 1)`` whether two
    cells of ``comp`` face each other across each vertical block edge, ``up`` ``(hb - 1, wb)``
    across each horizontal one; ``cost`` ``(hb, wb)`` the mean of ``cell_cost`` ``(H, W)`` over
    each block's cells of ``comp`` (None without ``cell_cost``).
    """
    n = _block_sums(comp, f, np.int32)
    hb, wb = n.shape
    right = np.zeros((hb, wb - 1), dtype=bool)
    across = comp[:, f - 1:-1:f] & comp[:, f::f]  # (h, edges): every f-th column pair
    right[:, :across.shape[1]] = _block_sums(across, 1, bool, rows=f)
    up = np.zeros((hb - 1, wb), dtype=bool)
    across = comp[f - 1:-1:f, :] & comp[f::f, :]  # (edges, w)
    up[:across.shape[0]] = _block_sums(across, f, bool, rows=1)
    cost = None
    if cell_cost is not None:
        cost = _block_sums(np.where(comp, cell_cost, 0.0), f, float) / np.maximum(n, 1)
    return n, right, up, cost


def patch_block_arrays(prior, comp: np.ndarray, f: int, box, cell_cost=None):
    """
    Return ``(arrays, region)``: :func:`block_arrays` of ``comp`` from ``prior``'s.

    ``prior``: those of cells that differ from ``comp`` only in ``box`` ``(r0, r1, c0, c1)``
    (and costs only there). The blocks that hold a cell of the box, and one more on each side
    (their edges), are recomputed, the rest copied; ``region`` ``(b0, b1, a0, a1)``: those
    blocks' rows and columns, outside which nothing differs.
    """
    h, w = comp.shape
    n0, right0, up0, cost0 = prior
    hb, wb = n0.shape
    r0, r1, c0, c1 = box
    b0, b1 = max(r0 // f - 1, 0), min(-(-r1 // f) + 1, hb)  # block rows
    a0, a1 = max(c0 // f - 1, 0), min(-(-c1 // f) + 1, wb)  # block columns
    rows, cols = slice(b0 * f, min(b1 * f, h)), slice(a0 * f, min(a1 * f, w))
    n, right, up, cost = (None if x is None else x.copy() for x in prior)
    sn, sright, sup, scost = block_arrays(comp[rows, cols], f,
                                          None if cell_cost is None else cell_cost[rows, cols])
    n[b0:b1, a0:a1] = sn
    right[b0:b1, a0:a1 - 1] = sright
    up[b0:b1 - 1, a0:a1] = sup
    if cost is not None:
        cost[b0:b1, a0:a1] = scost
    return (n, right, up, cost), (b0, b1, a0, a1)
