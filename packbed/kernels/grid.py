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

from packbed.kernels.jit import kernel

# Columns of the per-class tables: grid_sizes (float) and layout (int).
CELL_SIZE, CLASS_RMAX = 0, 1
NX, NY, NZ, HEAD_START, COLUMN_START = 0, 1, 2, 3, 4


def make_grids(cell_sizes, class_rmax, box):
    """Allocate the grids for classes with the given cell edges in a box (lx, ly, height).

    Returns (grid_sizes (nc, 2): cell edge and largest radius of each class; layout (nc, 5) int64:
    cells along x, y, z and where the class's cells and columns start in head and column_top;
    head; column_top). Two small tables rather than five arrays: every array passed to a kernel
    costs reference counting on each call of the per-event searches.
    """
    cell_sizes = np.asarray(cell_sizes, dtype=np.float64)
    n_classes = cell_sizes.size
    layout = np.empty((n_classes, 5), dtype=np.int64)
    for c, h in enumerate(cell_sizes):
        for axis in range(3):
            layout[c, axis] = max(1, math.ceil(box[axis] / h))
    cells = layout[:, NX] * layout[:, NY] * layout[:, NZ]
    columns = layout[:, NX] * layout[:, NY]
    layout[:, HEAD_START] = np.concatenate(([0], np.cumsum(cells)[:-1]))
    layout[:, COLUMN_START] = np.concatenate(([0], np.cumsum(columns)[:-1]))
    grid_sizes = np.column_stack((cell_sizes, np.asarray(class_rmax, dtype=np.float64)))
    head = np.full(int(cells.sum()), -1, dtype=np.int32)
    column_top = np.full(int(columns.sum()), -np.inf, dtype=np.float64)
    return np.ascontiguousarray(grid_sizes), layout, head, column_top


@kernel
def cell_index(x, h, n):
    """Cell coordinate of position x along an axis of n cells of edge h (clamped to the grid)."""
    i = math.floor(x / h)
    if i < 0:
        return 0
    if i >= n:
        return n - 1
    return i


@kernel
def grid_insert(i, c, x, y, z, grid_sizes, layout, head, column_top, next_in_cell):
    """Put settled sphere i of class c, centred at (x, y, z), into its grid and column record."""
    h = grid_sizes[c, CELL_SIZE]
    nx, ny, nz = layout[c, NX], layout[c, NY], layout[c, NZ]
    ix = cell_index(x, h, nx)
    iy = cell_index(y, h, ny)
    iz = cell_index(z, h, nz)
    cell = layout[c, HEAD_START] + (iz * nx + ix) * ny + iy
    next_in_cell[i] = head[cell]
    head[cell] = i
    col = layout[c, COLUMN_START] + ix * ny + iy
    if z > column_top[col]:
        column_top[col] = z
