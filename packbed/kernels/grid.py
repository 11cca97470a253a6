"""Cell grids of settled spheres, one grid per size class.

Each class has its own uniform grid (cell edge about one diameter of that class), stored as
linked lists: head[start + cell] is the last sphere put in the cell, next_in_cell[i] the one before.
A grid per class keeps the cost of a contact search bounded when spheres 30 times smaller than the
largest fill the gaps: a search for class c visits only cells sized for class c. Cells are numbered
layer by layer (z slowest), so the few layers at the growing bed surface, where nearly all searches
happen, are contiguous in memory however large the bed. Each grid also keeps the highest settled
centre of each vertical column, which gives the height a falling sphere starts from. Settled
spheres never move, so the grids only grow.
"""

import math

import numpy as np
from numba import njit


def make_grids(cell_sizes, box):
    """Allocate the grids for classes with the given cell edges in a box (lx, ly, height).

    Returns (dims (nc, 3) int64, head_start (nc,) int64, column_start (nc,) int64, head,
    column_top).
    """
    cell_sizes = np.asarray(cell_sizes, dtype=np.float64)
    n_classes = cell_sizes.size
    dims = np.empty((n_classes, 3), dtype=np.int64)
    for c, h in enumerate(cell_sizes):
        for axis in range(3):
            dims[c, axis] = max(1, math.ceil(box[axis] / h))
    cells = dims[:, 0] * dims[:, 1] * dims[:, 2]
    columns = dims[:, 0] * dims[:, 1]
    head_start = np.concatenate(([0], np.cumsum(cells)[:-1])).astype(np.int64)
    column_start = np.concatenate(([0], np.cumsum(columns)[:-1])).astype(np.int64)
    head = np.full(int(cells.sum()), -1, dtype=np.int32)
    column_top = np.full(int(columns.sum()), -np.inf, dtype=np.float64)
    return dims, head_start, column_start, head, column_top


@njit(cache=True, error_model="numpy")
def cell_index(x, h, n):
    """Cell coordinate of position x along an axis of n cells of edge h (clamped to the grid)."""
    i = math.floor(x / h)
    if i < 0:
        return 0
    if i >= n:
        return n - 1
    return i


@njit(cache=True, error_model="numpy")
def grid_insert(
    i, c, x, y, z, cell_sizes, dims, head_start, column_start, head, column_top, next_in_cell
):
    """Put settled sphere i of class c, centred at (x, y, z), into its grid and column record."""
    h = cell_sizes[c]
    nx, ny, nz = dims[c, 0], dims[c, 1], dims[c, 2]
    ix = cell_index(x, h, nx)
    iy = cell_index(y, h, ny)
    iz = cell_index(z, h, nz)
    cell = head_start[c] + (iz * nx + ix) * ny + iy
    next_in_cell[i] = head[cell]
    head[cell] = i
    col = column_start[c] + ix * ny + iy
    if z > column_top[col]:
        column_top[col] = z
