"""The kernels of packbed.check: overlaps by cell lists of its own, supports and force balance.

Written apart from the engine's grids and contact code (and from the analysis layer's contact
search), so that check() referees the engine rather than repeats it. Spheres come in classes of
similar radii; each class is binned on its own grid of cells at least one class diameter wide, its
coordinates copied in cell order so that a scan reads memory in sequence. Within a class a cell
meets itself and the 13 neighbours that follow it (each pair once); a sphere of a finer class
meets every cell of a coarser class's grid within its reach.
"""

from math import sqrt

import numpy as np

from packbed.kernels.container import (
    N_WALLS,
    NO_SUPPORT,
    wall_cradles,
    wall_gap,
    wall_index,
    wall_normal,
)
from packbed.kernels.deposition import ON_BOTTOM, RESTED, STUCK
from packbed.kernels.jit import kernel

# The 13 neighbour offsets (dx, dy, dz) that follow (0, 0, 0) in lexicographic order.
_FORWARD = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                     if (dx, dy, dz) > (0, 0, 0)], dtype=np.int64)
# Cells of a class's grid in check(): at most this many per sphere of the class (larger cells for
# a sparse class).
CELLS_PER_SPHERE = 8.0
# Bytes per sphere that check() holds at its peak beside the packing, not counting the cells (8
# bytes each): the coordinates and radius copied in cell order (32), the cell order, the contact
# counts and the report's contacts (24), while a class is binned its indices, their cell keys
# and the class of every sphere (24), and the masks of the finiteness test (8).
# packing.memory_estimate adds it to a build's; tests/test_memory.py measures it.
CHECK_BYTES_PER_SPHERE = 88
CHECK_BYTES_PER_CELL = 8
# Determinants of three unit contact normals below this leave the force balance unsolved.
SINGULAR_DET = 1e-14


@kernel
def _cell(x, cell, n):
    """Cell of coordinate x >= 0 on a grid from 0: x // cell clipped to [0, n - 1]."""
    k = x / cell
    if not k >= 0.0:
        return 0
    if k >= n:
        return n - 1
    return int(k)


@kernel
def bin_class(centers, origin, members, cell, dims):
    """Counting sort of the spheres ``members`` into the cells of one grid from ``origin``.

    Returns (order, start): members in cell order, and cell c's slice start[c]:start[c + 1].
    Coordinates are taken relative to origin here, sphere by sphere, so that no shifted copy of
    the centres is held (check's memory is part of what a build is allowed).
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    key = np.empty(members.size, dtype=np.int64)
    start = np.zeros(nx * ny * nz + 1, dtype=np.int64)
    for m in range(members.size):
        i = members[m]
        key[m] = ((_cell(centers[i, 0] - origin[0], cell, nx) * ny
                   + _cell(centers[i, 1] - origin[1], cell, ny)) * nz
                  + _cell(centers[i, 2] - origin[2], cell, nz))
        start[key[m] + 1] += 1
    for c in range(start.size - 1):
        start[c + 1] += start[c]
    order = np.empty(members.size, dtype=np.int64)
    for m in range(members.size):
        c = key[m]
        order[start[c]] = members[m]
        start[c] += 1
    # Each start[c] now holds the end of cell c, the start of cell c + 1: shift back by one.
    for c in range(start.size - 1, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
    return order, start


@kernel
def gather_class(centers, radii, origin, order):
    """x, y, z (relative to origin) and r of the spheres ``order``, in that order."""
    n = order.size
    x = np.empty(n)
    y = np.empty(n)
    z = np.empty(n)
    r = np.empty(n)
    for m in range(n):
        i = order[m]
        x[m] = centers[i, 0] - origin[0]
        y[m] = centers[i, 1] - origin[1]
        z[m] = centers[i, 2] - origin[2]
        r[m] = radii[i]
    return x, y, z, r


# Helpers below take and return scalars only: an array passed to a call inside the loops would
# cost numba's atomic reference counts on every call.


@kernel
def _meet(xa, ya, za, ra, ia, xb, yb, zb, rb, ib, same, contact_tol):
    """(depth, touching) of sphere ia against sphere ib (of the same class, or ib of a coarser
    class): the overlap relative to the smaller radius, and whether the gap is at most
    contact_tol. The gap is taken as profiles.contact_pairs takes it, less the radius of the
    lower index (same class) or of the coarser sphere first, so that both find the same
    contacts. Spheres clearly farther apart (by 1e-9 of the squared reach) than a contact
    return (-1, False) without a square root."""
    dx = xa - xb
    dy = ya - yb
    dz = za - zb
    d2 = dx * dx + dy * dy + dz * dz
    reach = ra + rb + contact_tol
    if d2 > reach * reach * (1.0 + 1e-9):
        return -1.0, False
    dist = sqrt(d2)
    first, second = (ra, rb) if same and ia < ib else (rb, ra)
    return (ra + rb - dist) / min(ra, rb), dist - first - second <= contact_tol


@kernel
def scan_within(x, y, z, r, ids, start, dims, tol, contact_tol, counts):
    """Overlaps and contacts among the spheres of one class: returns (count of pairs deeper
    than tol, worst depth (at least 0), i, j of the worst or -1) and adds to counts[m] the
    contacts of sphere m.

    x, y, z, r, ids, counts are the class's spheres in cell order (ids: their indices in the
    packing), start the cell offsets of a grid whose cells are at least a contact reach of the
    class, so that a cell meets only itself and the 13 neighbours after it.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    count, worst, wi, wj = 0, 0.0, -1, -1
    for ix in range(nx):
        for iy in range(ny):
            for iz in range(nz):
                c = (ix * ny + iy) * nz + iz
                for m in range(start[c], start[c + 1]):
                    xm, ym, zm, rm, im = x[m], y[m], z[m], r[m], ids[m]
                    # f = -1: the rest of the sphere's own cell; then the forward neighbours
                    for f in range(-1, _FORWARD.shape[0]):
                        if f < 0:
                            first, last = m + 1, start[c + 1]
                        else:
                            jx = ix + _FORWARD[f, 0]
                            jy = iy + _FORWARD[f, 1]
                            jz = iz + _FORWARD[f, 2]
                            if jx < 0 or jx >= nx or jy < 0 or jy >= ny or jz < 0 or jz >= nz:
                                continue
                            e = (jx * ny + jy) * nz + jz
                            first, last = start[e], start[e + 1]
                        for n in range(first, last):
                            depth, touching = _meet(xm, ym, zm, rm, im, x[n], y[n], z[n], r[n],
                                                    ids[n], True, contact_tol)
                            if depth > tol:
                                count += 1
                            if depth > worst:
                                worst, wi, wj = depth, im, ids[n]
                            if touching:
                                counts[m] += 1
                                counts[n] += 1
    return count, worst, wi, wj


@kernel
def scan_across(qx, qy, qz, qr, qids, qcounts, x, y, z, r, ids, start, cell, dims, rmax, tol,
                contact_tol, counts):
    """Overlaps and contacts of the query spheres (one finer class in cell order, qcounts
    theirs) with the spheres of a coarser class's grid (as for scan_within, its largest radius
    rmax, counts its spheres'): returns (count, worst, i, j) likewise."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    count, worst, wi, wj = 0, 0.0, -1, -1
    for q in range(qr.size):
        xq, yq, zq, rq, iq = qx[q], qy[q], qz[q], qr[q], qids[q]
        reach = rq + rmax + contact_tol
        x0, x1 = _cell(xq - reach, cell, nx), _cell(xq + reach, cell, nx)
        y0, y1 = _cell(yq - reach, cell, ny), _cell(yq + reach, cell, ny)
        z0, z1 = _cell(zq - reach, cell, nz), _cell(zq + reach, cell, nz)
        for ix in range(x0, x1 + 1):
            for iy in range(y0, y1 + 1):
                for iz in range(z0, z1 + 1):
                    c = (ix * ny + iy) * nz + iz
                    for n in range(start[c], start[c + 1]):
                        depth, touching = _meet(xq, yq, zq, rq, iq, x[n], y[n], z[n], r[n],
                                                ids[n], False, contact_tol)
                        if depth > tol:
                            count += 1
                        if depth > worst:
                            worst, wi, wj = depth, iq, ids[n]
                        if touching:
                            qcounts[q] += 1
                            counts[n] += 1
    return count, worst, wi, wj


@kernel
def sphere_checks(x, y, z, r, status, supports, dims, wall_normals, wall_offsets, tol, found):
    """One pass over the spheres for every check but the overlaps; returns the smallest support
    force of the rested spheres (-inf where their balance is singular, +inf without any).

    found[k] = (number, first sphere) of: 0 through a wall, the floor or the top (dims[2]) by more
    than tol r, 1 ON_BOTTOM not on the floor, 2 STUCK not touching its support, 3 RESTED not
    touching all three supports, 4 rested (and touching) but not held by non-negative forces
    (down to -tol) along the three normals, 5 unknown status. A support's gap is relative to the
    smaller radius (a wall's to the sphere's); an id that is neither a sphere nor a wall has an
    infinite gap and a zero normal. The forces f solve f0 n0 + f1 n1 + f2 n2 = e_z (Cramer's
    rule: f = ((n1 x n2)_z, (n2 x n0)_z, (n0 x n1)_z) / det, n the unit normals from the supports
    to the sphere).
    """
    found[:, 0] = 0
    found[:, 1] = -1
    bad = np.zeros(found.shape[0], dtype=np.bool_)
    touch = np.zeros((3, 4))  # gap, normal x, y, z of each support of the sphere in hand
    smallest = np.inf
    for i in range(r.size):
        bad[:] = False
        xi, yi, zi, ri = x[i], y[i], z[i], r[i]
        slack = tol * ri
        outside = zi < ri - slack or zi > dims[2] - ri + slack
        for w in range(N_WALLS):
            outside = outside or wall_gap(wall_normals, wall_offsets, w, xi, yi, zi, ri) < -slack
        bad[0] = outside
        held_by = 1 if status[i] == STUCK else 3 if status[i] == RESTED else 0
        # A rest on two supports: a wall and a sphere at the lowest point of their groove
        # (wall_cradles; the third support id unused).
        cradled = False
        if status[i] == RESTED and supports[i, 2] == NO_SUPPORT:
            s0, s1 = supports[i, 0], supports[i, 1]
            sw, ss = (s0, s1) if s0 < 0 else (s1, s0)
            w = wall_index(sw)
            cradled = (sw < 0 and ss >= 0 and 0 <= w < N_WALLS
                       and wall_cradles(wall_normals, wall_offsets, w, xi, yi, x[ss], y[ss]))
        for k in range(held_by):
            s = supports[i, k]
            w = wall_index(s)
            if s >= 0:
                dx, dy, dz = xi - x[s], yi - y[s], zi - z[s]
                dist = sqrt(dx * dx + dy * dy + dz * dz)
                touch[k, 0] = (dist - ri - r[s]) / min(ri, r[s])
                touch[k, 1], touch[k, 2], touch[k, 3] = dx / dist, dy / dist, dz / dist
            elif 0 <= w < N_WALLS:
                touch[k, 0] = wall_gap(wall_normals, wall_offsets, w, xi, yi, zi, ri) / ri
                touch[k, 1], touch[k, 2], touch[k, 3] = wall_normal(
                    wall_normals, wall_offsets, w, xi, yi, zi
                )
            else:
                touch[k, 0], touch[k, 1], touch[k, 2], touch[k, 3] = np.inf, 0.0, 0.0, 0.0
        if status[i] == ON_BOTTOM:
            bad[1] = abs(zi - ri) > slack
        elif status[i] == STUCK:
            bad[2] = abs(touch[0, 0]) > tol
        elif status[i] == RESTED and cradled:
            # On a curved wall and one sphere at the lowest point of their groove: gravity in
            # the plane of the two normals, e_z = f0 n0 + f1 n1 (the 2 x 2 normal equations),
            # held when both forces are at least -tol and the residual is within tol.
            bad[3] = max(abs(touch[0, 0]), abs(touch[1, 0])) > tol
            ax, ay, az = touch[0, 1], touch[0, 2], touch[0, 3]
            bx, by, bz = touch[1, 1], touch[1, 2], touch[1, 3]
            k = ax * bx + ay * by + az * bz
            det = 1.0 - k * k
            force = -np.inf
            if det > SINGULAR_DET:
                f0 = (az - k * bz) / det
                f1 = (bz - k * az) / det
                rx, ry, rz = f0 * ax + f1 * bx, f0 * ay + f1 * by, f0 * az + f1 * bz - 1.0
                if sqrt(rx * rx + ry * ry + rz * rz) <= tol:
                    force = min(f0, f1)
            smallest = min(smallest, force)
            bad[4] = not force >= -tol and not bad[3]
        elif status[i] == RESTED:
            bad[3] = max(abs(touch[0, 0]), abs(touch[1, 0]), abs(touch[2, 0])) > tol
            ax, ay, az = touch[0, 1], touch[0, 2], touch[0, 3]
            bx, by, bz = touch[1, 1], touch[1, 2], touch[1, 3]
            cx, cy, cz = touch[2, 1], touch[2, 2], touch[2, 3]
            x12x, x12y, x12z = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx
            det = ax * x12x + ay * x12y + az * x12z
            force = -np.inf
            if abs(det) > SINGULAR_DET:
                force = min(x12z / det, (cx * ay - cy * ax) / det, (ax * by - ay * bx) / det)
            smallest = min(smallest, force)
            bad[4] = not force >= -tol and not bad[3]
        else:
            bad[5] = True
        for k in range(bad.size):
            if bad[k]:
                if found[k, 0] == 0:
                    found[k, 1] = i
                found[k, 0] += 1
    return smallest
