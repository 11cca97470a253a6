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

from packbed.kernels.container import N_WALLS, WALL_ID_BASE
from packbed.kernels.deposition import ON_BOTTOM, RESTED, STUCK
from packbed.kernels.jit import kernel

# The 13 neighbour offsets (dx, dy, dz) that follow (0, 0, 0) in lexicographic order.
_FORWARD = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                     if (dx, dy, dz) > (0, 0, 0)], dtype=np.int64)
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
def bin_class(x, y, z, members, cell, dims):
    """Counting sort of the spheres ``members`` into the cells of one grid.

    Returns (order, start): members in cell order, and cell c's slice start[c]:start[c + 1].
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    key = np.empty(members.size, dtype=np.int64)
    start = np.zeros(nx * ny * nz + 1, dtype=np.int64)
    for m in range(members.size):
        i = members[m]
        key[m] = (_cell(x[i], cell, nx) * ny + _cell(y[i], cell, ny)) * nz + _cell(z[i], cell, nz)
        start[key[m] + 1] += 1
    for c in range(start.size - 1):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(members.size, dtype=np.int64)
    for m in range(members.size):
        order[fill[key[m]]] = members[m]
        fill[key[m]] += 1
    return order, start


@kernel
def _meet(xa, ya, za, ra, ia, xb, yb, zb, rb, ib, same, tol, contact_tol, tally, worst):
    """Sphere ia against sphere ib (of the same class, or ib of a coarser class): an overlap
    deeper than tol (relative to the smaller radius) is counted in tally[0], the deepest kept
    in worst[0] and tally[1:]; returns whether they touch (gap at most contact_tol). The gap is
    taken as profiles.contact_pairs takes it, less the radius of the lower index (same class)
    or of the coarser sphere first, so that both find the same contacts."""
    dx = xa - xb
    dy = ya - yb
    dz = za - zb
    dist = sqrt(dx * dx + dy * dy + dz * dz)
    depth = (ra + rb - dist) / min(ra, rb)
    if depth > tol:
        tally[0] += 1
    if depth > worst[0]:
        worst[0], tally[1], tally[2] = depth, ia, ib
    first, second = (ra, rb) if same and ia < ib else (rb, ra)
    return dist - first - second <= contact_tol


@kernel
def scan_within(x, y, z, r, ids, start, dims, tol, contact_tol, tally, worst, counts):
    """Overlaps and contacts among the spheres of one class (see _meet); counts[m] gets the
    contacts of sphere m.

    x, y, z, r, ids, counts are the class's spheres in cell order (ids: their indices in the
    packing), start the cell offsets of a grid whose cells are at least a contact reach of the
    class, so that a cell meets only itself and the 13 neighbours after it.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    for ix in range(nx):
        for iy in range(ny):
            for iz in range(nz):
                c = (ix * ny + iy) * nz + iz
                for m in range(start[c], start[c + 1]):
                    xm, ym, zm, rm, im = x[m], y[m], z[m], r[m], ids[m]
                    for n in range(m + 1, start[c + 1]):
                        if _meet(xm, ym, zm, rm, im, x[n], y[n], z[n], r[n], ids[n], True, tol,
                                 contact_tol, tally, worst):
                            counts[m] += 1
                            counts[n] += 1
                    for f in range(_FORWARD.shape[0]):
                        jx, jy, jz = ix + _FORWARD[f, 0], iy + _FORWARD[f, 1], iz + _FORWARD[f, 2]
                        if jx < 0 or jx >= nx or jy < 0 or jy >= ny or jz < 0 or jz >= nz:
                            continue
                        e = (jx * ny + jy) * nz + jz
                        for n in range(start[e], start[e + 1]):
                            if _meet(xm, ym, zm, rm, im, x[n], y[n], z[n], r[n], ids[n], True,
                                     tol, contact_tol, tally, worst):
                                counts[m] += 1
                                counts[n] += 1


@kernel
def scan_across(qx, qy, qz, qr, qids, qcounts, x, y, z, r, ids, start, cell, dims, rmax, tol,
                contact_tol, tally, worst, counts):
    """Overlaps and contacts of the query spheres (one finer class in cell order, qcounts
    theirs) with the spheres of a coarser class's grid (as for scan_within, its largest radius
    rmax, counts its spheres')."""
    nx, ny, nz = dims[0], dims[1], dims[2]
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
                        if _meet(xq, yq, zq, rq, iq, x[n], y[n], z[n], r[n], ids[n], False, tol,
                                 contact_tol, tally, worst):
                            qcounts[q] += 1
                            counts[n] += 1


@kernel
def _support_gap(x, y, z, r, i, s, wall_normals, wall_offsets):
    """(gap, nx, ny, nz): the gap between sphere i and its support s relative to the smaller
    radius (a wall: to r_i) and the unit normal from the support to the sphere; an id that is
    neither a sphere nor a wall gives an infinite gap and a zero normal."""
    if s >= 0:
        dx, dy, dz = x[i] - x[s], y[i] - y[s], z[i] - z[s]
        dist = sqrt(dx * dx + dy * dy + dz * dz)
        return (dist - r[i] - r[s]) / min(r[i], r[s]), dx / dist, dy / dist, dz / dist
    w = WALL_ID_BASE - s
    if 0 <= w < N_WALLS:
        nx, ny, nz = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
        along = nx * x[i] + ny * y[i] + nz * z[i]
        return (along - wall_offsets[w] - r[i]) / r[i], nx, ny, nz
    return np.inf, 0.0, 0.0, 0.0


@kernel
def _note(found, k, i, bad):
    """Count sphere i under problem k of sphere_checks if bad, remembering the first."""
    if bad:
        if found[k, 0] == 0:
            found[k, 1] = i
        found[k, 0] += 1


@kernel
def sphere_checks(x, y, z, r, status, supports, box, wall_normals, wall_offsets, tol, found):
    """One pass over the spheres for every check but the overlaps; returns the smallest support
    force of the rested spheres (-inf where their balance is singular, +inf without any).

    found[k] = (number, first sphere) of: 0 outside the box by more than tol r, 1 'bottom' not
    on the floor, 2 stuck not touching its support, 3 rested not touching all three supports,
    4 rested (and touching) but not held by non-negative forces (down to -tol) along the three
    normals, 5 unknown status. The forces f solve f0 n0 + f1 n1 + f2 n2 = e_z (Cramer's rule:
    f = ((n1 x n2)_z, (n2 x n0)_z, (n0 x n1)_z) / det).
    """
    found[:, 0] = 0
    found[:, 1] = -1
    smallest = np.inf
    for i in range(r.size):
        slack = tol * r[i]
        lo = r[i] - slack
        _note(found, 0, i, x[i] < lo or x[i] > box[0] - r[i] + slack or y[i] < lo
              or y[i] > box[1] - r[i] + slack or z[i] < lo or z[i] > box[2] - r[i] + slack)
        if status[i] == ON_BOTTOM:
            _note(found, 1, i, abs(z[i] - r[i]) > slack)
        elif status[i] == STUCK:
            gap = _support_gap(x, y, z, r, i, supports[i, 0], wall_normals, wall_offsets)[0]
            _note(found, 2, i, abs(gap) > tol)
        elif status[i] == RESTED:
            g0, ax, ay, az = _support_gap(x, y, z, r, i, supports[i, 0], wall_normals,
                                          wall_offsets)
            g1, bx, by, bz = _support_gap(x, y, z, r, i, supports[i, 1], wall_normals,
                                          wall_offsets)
            g2, cx, cy, cz = _support_gap(x, y, z, r, i, supports[i, 2], wall_normals,
                                          wall_offsets)
            untouched = max(abs(g0), abs(g1), abs(g2)) > tol
            _note(found, 3, i, untouched)
            # n0 = a, n1 = b, n2 = c; x12 = b x c
            x12x, x12y, x12z = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx
            det = ax * x12x + ay * x12y + az * x12z
            force = -np.inf
            if abs(det) > SINGULAR_DET:
                force = min(x12z / det, (cx * ay - cy * ax) / det, (ax * by - ay * bx) / det)
            smallest = min(smallest, force)
            _note(found, 4, i, not force >= -tol and not untouched)
        else:
            _note(found, 5, i, True)
    return smallest
