"""Geometric sphere-sphere contacts (gap <= tol) found with one uniform cell list per size class.

A query sphere scans the cells of one class's grid that lie within its reach (its radius plus
the class's largest radius plus the tolerance). With one grid per size class, a coarse sphere
scans many small cells of the fine grid and a fine sphere few large cells of the coarse grid, so
mixtures with large size ratios stay linear in the number of spheres.
"""

from math import floor, sqrt

import numpy as np

from packbed.kernels.jit import kernel


@kernel
def _cell_index(x, cell, n):
    """Cell index of coordinate x on a grid of n cells of size cell, clipped to the grid."""
    k = floor(x / cell)
    return min(max(k, 0), n - 1)


@kernel
def build_grid(centers, members, cell, dims):
    """Counting-sort ``members`` into cells: returns (sorted members, cell start offsets)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    ncell = nx * ny * nz
    ids = np.empty(members.size, dtype=np.int64)
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for m in range(members.size):
        c = centers[members[m]]
        ix = _cell_index(c[0], cell[0], nx)
        iy = _cell_index(c[1], cell[1], ny)
        iz = _cell_index(c[2], cell[2], nz)
        ids[m] = (ix * ny + iy) * nz + iz
        counts[ids[m] + 1] += 1
    start = np.cumsum(counts)
    fill = start[:-1].copy()
    order = np.empty(members.size, dtype=np.int64)
    for m in range(members.size):
        order[fill[ids[m]]] = members[m]
        fill[ids[m]] += 1
    return order, start


@kernel
def _scan(centers, radii, tol, queries, grid, start, cell, dims, rmax, same, offsets, pairs, fill):
    """Count (fill=False) or write (fill=True) the contacts of each query with the grid."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    counts = np.zeros(queries.size, dtype=np.int64)
    for q in range(queries.size):
        # Scalars only per query: a row view or a small array made here would cost numba's
        # atomic reference counting (or an allocation) for every query.
        i = queries[q]
        xi, yi, zi = centers[i, 0], centers[i, 1], centers[i, 2]
        reach = radii[i] + rmax + tol
        x0, x1 = _cell_index(xi - reach, cell[0], nx), _cell_index(xi + reach, cell[0], nx)
        y0, y1 = _cell_index(yi - reach, cell[1], ny), _cell_index(yi + reach, cell[1], ny)
        z0, z1 = _cell_index(zi - reach, cell[2], nz), _cell_index(zi + reach, cell[2], nz)
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                for iz in range(z0, z1 + 1):
                    c = (ix * ny + iy) * nz + iz
                    for m in range(start[c], start[c + 1]):
                        j = grid[m]
                        if same and j <= i:
                            continue
                        dx = centers[j, 0] - xi
                        dy = centers[j, 1] - yi
                        dz = centers[j, 2] - zi
                        gap = sqrt(dx * dx + dy * dy + dz * dz) - radii[i] - radii[j]
                        if gap <= tol:
                            if fill:
                                slot = offsets[q] + counts[q]
                                pairs[slot, 0] = min(i, j)
                                pairs[slot, 1] = max(i, j)
                            counts[q] += 1
    return counts


@kernel
def grid_contacts(centers, radii, tol, queries, grid, start, cell, dims, rmax, same):
    """Contact pairs (i, j), i < j, between each query sphere and the spheres of one grid.

    ``same`` says the queries are the grid's own members: each pair is then reported once.
    """
    empty_offsets = np.zeros(queries.size, dtype=np.int64)
    empty_pairs = np.zeros((0, 2), dtype=np.int64)
    counts = _scan(
        centers,
        radii,
        tol,
        queries,
        grid,
        start,
        cell,
        dims,
        rmax,
        same,
        empty_offsets,
        empty_pairs,
        False,
    )
    offsets = np.zeros(queries.size, dtype=np.int64)
    total = 0
    for q in range(queries.size):
        offsets[q] = total
        total += counts[q]
    pairs = np.empty((total, 2), dtype=np.int64)
    _scan(centers, radii, tol, queries, grid, start, cell, dims, rmax, same, offsets, pairs, True)
    return pairs
