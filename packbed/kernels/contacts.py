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
def _scan(centers, radii, tol, queries, grid, start, cell, dims, rmax, same, offsets, pairs, fill,
          per_sphere):
    """Count (fill=False) or write (fill=True) the contacts of each query with the grid; a
    non-empty ``per_sphere`` also gets one for each sphere of each contact."""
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
                            if per_sphere.size:
                                per_sphere[i] += 1
                                per_sphere[j] += 1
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
        empty_offsets[:0],
    )
    offsets = np.zeros(queries.size, dtype=np.int64)
    total = 0
    for q in range(queries.size):
        offsets[q] = total
        total += counts[q]
    pairs = np.empty((total, 2), dtype=np.int64)
    _scan(centers, radii, tol, queries, grid, start, cell, dims, rmax, same, offsets, pairs, True,
          offsets[:0])
    return pairs


# The 13 neighbour offsets (dx, dy, dz) that follow (0, 0, 0) in lexicographic order.
_FORWARD = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                     if (dx, dy, dz) > (0, 0, 0)], dtype=np.int64)


@kernel
def _count_if_touching(x, y, z, r, ids, m, n, tol, counts):
    """One for each of spheres m and n (in cell order) if their gap is at most tol; the gap is
    computed as _scan computes it (the smaller index's radius taken off first)."""
    dx = x[n] - x[m]
    dy = y[n] - y[m]
    dz = z[n] - z[m]
    lo, hi = (m, n) if ids[m] < ids[n] else (n, m)
    if sqrt(dx * dx + dy * dy + dz * dz) - r[lo] - r[hi] <= tol:
        counts[m] += 1
        counts[n] += 1


@kernel
def class_contact_counts(x, y, z, r, ids, start, dims, tol, per_sphere):
    """Add to per_sphere the contacts among the spheres of one class: x, y, z, r, ids are its
    spheres in cell order (ids their indices), on a grid whose cells are at least a contact
    reach in every axis, so a cell meets only itself and the 13 neighbours after it."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    counts = np.zeros(ids.size, dtype=np.int64)  # in cell order: written near where it is read
    for ix in range(nx):
        for iy in range(ny):
            for iz in range(nz):
                c = (ix * ny + iy) * nz + iz
                for m in range(start[c], start[c + 1]):
                    for n in range(m + 1, start[c + 1]):
                        _count_if_touching(x, y, z, r, ids, m, n, tol, counts)
                    for f in range(_FORWARD.shape[0]):
                        jx, jy, jz = ix + _FORWARD[f, 0], iy + _FORWARD[f, 1], iz + _FORWARD[f, 2]
                        if jx < 0 or jx >= nx or jy < 0 or jy >= ny or jz < 0 or jz >= nz:
                            continue
                        e = (jx * ny + jy) * nz + jz
                        for n in range(start[e], start[e + 1]):
                            _count_if_touching(x, y, z, r, ids, m, n, tol, counts)
    for m in range(ids.size):
        per_sphere[ids[m]] += counts[m]


@kernel
def grid_contact_counts(centers, radii, tol, queries, grid, start, cell, dims, rmax, per_sphere):
    """Add to per_sphere[i] the contacts of sphere i between the queries (another class) and
    one grid, found as grid_contacts finds them, without listing the pairs."""
    none = np.zeros(0, dtype=np.int64)
    _scan(centers, radii, tol, queries, grid, start, cell, dims, rmax, False, none,
          np.zeros((0, 2), dtype=np.int64), False, per_sphere)
