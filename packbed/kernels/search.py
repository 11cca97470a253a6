"""The grid search for a moving sphere's first contact: the height a fall starts from, the first
sphere met along a vertical fall, and the first sphere met along an arc.

The settled spheres are found through the per-class cell grids of packbed.kernels.grid; each
search visits the cells of every size class within reach of the path.
"""

import math

from packbed.kernels.arcs import arc_extent, sphere_arc_coefficients
from packbed.kernels.contact_lists import member
from packbed.kernels.geometry import entering_root, may_enter
from packbed.kernels.grid import (
    CELL_SIZE,
    CLASS_RMAX,
    COLUMN_START,
    HEAD_START,
    NX,
    NY,
    NZ,
    NZ_ALLOC,
    cell_index,
)
from packbed.kernels.jit import inlined, kernel

# Roots of a just-released support closer than this (radians or diameters) to the start of the
# next path are the release point itself, not a new touch.
RELEASE_SKIP = 1e-9


@kernel
def start_height(px, py, r, grid_sizes, layout, column_top):
    """A height above every settled sphere the falling sphere could touch (at least the floor)."""
    z = r
    for c in range(grid_sizes.shape[0]):
        h = grid_sizes[c, CELL_SIZE]
        reach = r + grid_sizes[c, CLASS_RMAX]
        nx, ny = layout[c, NX], layout[c, NY]
        ix0 = cell_index(px - reach, h, nx)
        ix1 = cell_index(px + reach, h, nx)
        iy0 = cell_index(py - reach, h, ny)
        iy1 = cell_index(py + reach, h, ny)
        for ix in range(ix0, ix1 + 1):
            base = layout[c, COLUMN_START] + ix * ny
            for iy in range(iy0, iy1 + 1):
                top = column_top[base + iy]
                if top + reach > z:
                    z = top + reach
    return z


@inlined
def fall_event(
    px,
    py,
    pz,
    r,
    floor_z,
    touching,
    n_touching,
    released,
    n_released,
    centers,
    radii,
    grid_sizes,
    layout,
    head,
    next_in_cell,
):
    """First event of a vertical descent from (px, py, pz) to the centre height floor_z (r: the
    floor): (height reached, sphere hit or -1 = none before floor_z), ignoring the spheres of
    touching[:n_touching] (contacts kept during the descent).

    The landing height is computed from the sphere hit (or floor_z) alone, not from pz, so that
    where the fall started (which depends on the grid) leaves no trace in the result.
    """
    best_t = pz - floor_z
    best_z = floor_z
    best = -1
    skip = RELEASE_SKIP * r
    for c in range(grid_sizes.shape[0]):
        h = grid_sizes[c, CELL_SIZE]
        reach = r + grid_sizes[c, CLASS_RMAX]
        nx, ny, nz = layout[c, NX], layout[c, NY], layout[c, NZ]
        ix0 = cell_index(px - reach, h, nx)
        ix1 = cell_index(px + reach, h, nx)
        iy0 = cell_index(py - reach, h, ny)
        iy1 = cell_index(py + reach, h, ny)
        # The layers above the allocated ones are empty: start from the highest allocated.
        iz = min(cell_index(pz, h, nz), layout[c, NZ_ALLOC] - 1)
        while iz >= 0:
            # Every sphere of this layer is hit, if at all, at least this far down.
            if pz - ((iz + 1) * h + reach) >= best_t:
                break
            for ix in range(ix0, ix1 + 1):
                for iy in range(iy0, iy1 + 1):
                    j = head[layout[c, HEAD_START] + (iz * nx + ix) * ny + iy]
                    while j >= 0:
                        dx = px - centers[j, 0]
                        dy = py - centers[j, 1]
                        rr = r + radii[j]
                        h2 = rr * rr - dx * dx - dy * dy
                        if h2 > 0.0 and not member(j, touching, n_touching):
                            z_touch = centers[j, 2] + math.sqrt(h2)
                            t = pz - z_touch
                            ok = t >= skip if member(j, released, n_released) else t >= -1e-12 * rr
                            if ok and t < best_t:
                                best_t = max(t, 0.0)
                                best_z = min(z_touch, pz)
                                best = j
                        j = next_in_cell[j]
            iz -= 1
    return best_z, best


@inlined
def arc_sphere_event(
    qx,
    qy,
    qz,
    rho,
    ux,
    uy,
    uz,
    vx,
    vy,
    vz,
    r,
    s_limit,
    contact0,
    contact1,
    released,
    n_released,
    centers,
    radii,
    grid_sizes,
    layout,
    head,
    next_in_cell,
):
    """First new sphere contact along the arc before s_limit: (s, sphere) or (s_limit, -1).

    The arc is Q + rho (cos s u + sin s v) and its one or two supports are contact0 and contact1
    (NO_SUPPORT when unused), all given as scalars: arrays crossing this hot call cost two atomic
    reference-count updates each.

    The arc is searched in pieces of up to four diameters of the moving sphere (at most a radian),
    nearest first, so a long arc over a large support visits only the cells near its early part
    when a contact comes soon; each piece visits the cells of every size class within reach of it,
    and spheres are first tested against a bounding sphere of the piece.
    """
    best_s = s_limit
    best = -1
    piece = min(max(8.0 * r / rho, 1e-3), 1.0)
    cos_end, sin_end = math.cos(best_s), math.sin(best_s)
    s0 = 0.0
    c1, n1 = 1.0, 0.0  # cos and sin of s0, carried over from the piece before
    searching = True
    while searching and s0 < best_s:
        s1 = min(s0 + piece, best_s)
        # Each end's cosine and sine computed once: the start is the last piece's end, and an
        # end at best_s has them in (cos_end, sin_end). The same values, fewer sincos calls.
        c0, n0 = c1, n1
        if s1 == best_s:
            c1, n1 = cos_end, sin_end
        else:
            c1, n1 = math.cos(s1), math.sin(s1)
        x_lo, x_hi = arc_extent(qx, rho, ux, vx, c0, n0, c1, n1)
        y_lo, y_hi = arc_extent(qy, rho, uy, vy, c0, n0, c1, n1)
        z_lo, z_hi = arc_extent(qz, rho, uz, vz, c0, n0, c1, n1)
        # The piece lies within bound of its middle point (mx, my, mz): cells and spheres farther
        # than bound + reach from it cannot be touched on this piece.
        s_mid = 0.5 * (s0 + s1)
        cm, nm = math.cos(s_mid), math.sin(s_mid)
        mx = qx + rho * (cm * ux + nm * vx)
        my = qy + rho * (cm * uy + nm * vy)
        mz = qz + rho * (cm * uz + nm * vz)
        bound = 2.0 * rho * math.sin(0.25 * (s1 - s0)) * (1.0 + 1e-12)
        for c in range(grid_sizes.shape[0]):
            h = grid_sizes[c, CELL_SIZE]
            reach = r + grid_sizes[c, CLASS_RMAX]
            limit2 = (bound + reach) ** 2
            nx, ny, nz = layout[c, NX], layout[c, NY], layout[c, NZ]
            ix0 = cell_index(x_lo - reach, h, nx)
            ix1 = cell_index(x_hi + reach, h, nx)
            iy0 = cell_index(y_lo - reach, h, ny)
            iy1 = cell_index(y_hi + reach, h, ny)
            iz0 = cell_index(z_lo - reach, h, nz)
            # Layers above the allocated ones are empty: the same non-empty cells, in the same
            # order, as in a grid over the whole box.
            iz1 = min(cell_index(z_hi + reach, h, nz), layout[c, NZ_ALLOC] - 1)
            for iz in range(iz0, iz1 + 1):
                gz = max(0.0, iz * h - mz, mz - (iz + 1) * h)
                for ix in range(ix0, ix1 + 1):
                    gx = max(0.0, ix * h - mx, mx - (ix + 1) * h)
                    gxz = gx * gx + gz * gz
                    if gxz > limit2:
                        continue
                    base = layout[c, HEAD_START] + (iz * nx + ix) * ny
                    for iy in range(iy0, iy1 + 1):
                        gy = max(0.0, iy * h - my, my - (iy + 1) * h)
                        if gxz + gy * gy > limit2:
                            continue
                        j = head[base + iy]
                        while j >= 0:
                            ex = mx - centers[j, 0]
                            ey = my - centers[j, 1]
                            ez = mz - centers[j, 2]
                            rr = r + radii[j]
                            if ex * ex + ey * ey + ez * ez > (bound + rr) ** 2:
                                j = next_in_cell[j]
                                continue
                            D, A, B = sphere_arc_coefficients(
                                qx, qy, qz, rho, ux, uy, uz, vx, vy, vz,
                                centers[j, 0], centers[j, 1], centers[j, 2], rr
                            )
                            h_tol = 1e-12 * rr * rr
                            # Cheap bounds first: the gap never closes when D > |(A, B)|,
                            # nor (over at most half a turn) when no root is before best_s.
                            if (
                                (D <= 0.0 or D * D < A * A + B * B)
                                and (
                                    best_s > math.pi or may_enter(D, A, B, cos_end, sin_end, h_tol)
                                )
                                and j != contact0
                                and j != contact1
                            ):
                                skip = RELEASE_SKIP if member(j, released, n_released) else 0.0
                                s = entering_root(D, A, B, best_s, h_tol, skip)
                                if s < best_s:
                                    best_s = s
                                    best = j
                                    cos_end, sin_end = math.cos(s), math.sin(s)
                            j = next_in_cell[j]
        # One way out of the loop (no break): numba can then prune the arrays' reference counts.
        searching = best < 0 or best_s > s1
        s0 = s1
    return best_s, best
