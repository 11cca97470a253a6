"""Cell grids of settled spheres, one grid per size class.

Each class has its own uniform grid (cell edge chosen by the caller, about two diameters of that
class), stored as linked lists: head[start + cell] is the last sphere put in the cell,
next_in_cell[i] the one before. A grid per class keeps the cost of a contact search bounded when
spheres 30 times smaller than the largest fill the gaps: a search for class c visits only cells
sized for class c. Cells are numbered layer by layer (z slowest), so the few layers at the growing
bed surface, where nearly all searches happen, are contiguous in memory however large the bed.

Only the layers from the floor up to a height that grows with the bed are allocated (grow_grids,
called between deposition calls, never per sphere): the cells above hold no sphere, so a search
skips them and visits exactly the cells it would visit in a grid over the whole container. Each
grid also keeps the highest settled centre of each vertical column, which gives the height a
falling sphere starts from. Settled spheres never move, so the grids only grow.
"""

import math

import numpy as np

from packbed.kernels.jit import kernel

# Columns of the per-class tables: grid_sizes (float) and layout (int).
CELL_SIZE, CLASS_RMAX = 0, 1
NX, NY, NZ, HEAD_START, COLUMN_START, NZ_ALLOC = 0, 1, 2, 3, 4, 5
# Layers allocated beyond what the bed needs, as a fraction of those it has: the geometric growth
# that makes the total cost of copying the grids a fixed multiple of their final size.
GROWTH = 0.5


def make_grids(cell_sizes, class_rmax, box, height=0.0):
    """Allocate the grids for classes with the given cell edges in a box (lx, ly, box height),
    with the layers up to `height` (at least one per class).

    Returns (grid_sizes (nc, 2): cell edge and largest radius of each class; layout (nc, 6) int64:
    cells along x, y, z (the whole box), where the class's cells and columns start in head and
    column_top, and the layers allocated; head; column_top). Two small tables rather than six
    arrays: every array passed to a kernel costs reference counting on each call of the per-event
    searches.
    """
    cell_sizes = np.asarray(cell_sizes, dtype=np.float64)
    layout = grid_layout(cell_sizes, box)
    columns = layout[:, NX] * layout[:, NY]
    grid_sizes = np.column_stack((cell_sizes, np.asarray(class_rmax, dtype=np.float64)))
    column_top = np.full(int(columns.sum()), -np.inf, dtype=np.float64)
    head = np.empty(0, dtype=np.int32)
    grid_sizes = np.ascontiguousarray(grid_sizes)
    return (grid_sizes, *grow_grids(grid_sizes, layout, head, height)[:2], column_top)


def grid_layout(cell_sizes, box):
    """The layout table of grids with these cell edges in box, no layer allocated yet."""
    layout = np.zeros((len(cell_sizes), 6), dtype=np.int64)
    for c, h in enumerate(cell_sizes):
        for axis in range(3):
            layout[c, axis] = max(1, math.ceil(box[axis] / h))
    columns = layout[:, NX] * layout[:, NY]
    layout[:, COLUMN_START] = np.concatenate(([0], np.cumsum(columns)[:-1]))
    return layout


def layers_needed(grid_sizes, layout, height):
    """Layers of each class that hold every centre up to `height`, capped at the box's."""
    needed = np.floor(height / grid_sizes[:, CELL_SIZE]).astype(np.int64) + 1
    return np.minimum(np.maximum(needed, 1), layout[:, NZ])


def grow_grids(grid_sizes, layout, head, height):
    """The grids with at least the layers up to `height`, plus GROWTH more when they must grow.

    Returns (layout, head, covered): new tables (the given ones are left as they are; the cells
    keep their spheres) and covered_height of the new layout.
    """
    needed = layers_needed(grid_sizes, layout, height)
    new_layout = layout.copy()
    short = needed > layout[:, NZ_ALLOC]
    if np.any(short):
        grown = np.minimum(np.ceil(needed * (1.0 + GROWTH)).astype(np.int64), layout[:, NZ])
        new_layout[short, NZ_ALLOC] = grown[short]
        layer = layout[:, NX] * layout[:, NY]
        cells = layer * new_layout[:, NZ_ALLOC]
        new_layout[:, HEAD_START] = np.concatenate(([0], np.cumsum(cells)[:-1]))
        new_head = np.full(int(cells.sum()), -1, dtype=np.int32)
        for c in range(layout.shape[0]):
            old = int(layer[c] * layout[c, NZ_ALLOC])
            if old:
                start, new_start = int(layout[c, HEAD_START]), int(new_layout[c, HEAD_START])
                new_head[new_start:new_start + old] = head[start:start + old]
        head = new_head
    return new_layout, head, covered_height(grid_sizes, new_layout)


def covered_height(grid_sizes, layout):
    """Height below which a centre falls in an allocated layer of every class (inf: all are)."""
    partial = layout[:, NZ_ALLOC] < layout[:, NZ]
    if not np.any(partial):
        return math.inf
    return float(np.min(layout[partial, NZ_ALLOC] * grid_sizes[partial, CELL_SIZE]))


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
    """Put settled sphere i of class c, centred at (x, y, z), into its grid and column record.

    z must lie in an allocated layer of the class (below covered_height).
    """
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
