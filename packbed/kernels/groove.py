"""The second path type of the quasi-static model: a sphere rolling in the groove of a curved wall
and one support sphere (docs/model.md, "Containers").

Its centre moves on the intersection of the cylinder of radius rw = rt - r about the tube's axis
and the sphere of radius rs = r + r_c about the support's centre, parametrised by the azimuth phi
about the axis (packbed.kernels.cylinder's groove functions). groove_step finds where the path
ends (its lowest point, or where either support's force falls to zero: cylinder.groove_end) and
the first event before that: the floor (closed form) or another sphere (conservative
advancement, cylinder.groove_sphere_root, on the spheres of the cells the path's bounding box
reaches). The settle step of packbed.kernels.deposition calls it where its support problem
leaves the sphere on a cylinder wall and one sphere.
"""

import math

import numpy as np

from packbed.kernels import cylinder
from packbed.kernels.grid import (
    CELL_SIZE,
    CLASS_RMAX,
    HEAD_START,
    NX,
    NY,
    NZ,
    NZ_ALLOC,
    cell_index,
)
from packbed.kernels.jit import inlined

# How a groove step ends beyond cylinder.groove_end's kinds (GROOVE_LOWEST, GROOVE_SUPPORT_RELEASE,
# GROOVE_WALL_RELEASE): on the floor, at a new sphere contact, or at the last point the contact
# search proved free when it ran out of steps (the settle step goes on from there).
GROOVE_FLOOR = 3
GROOVE_CONTACT = 4
GROOVE_SAFE_POINT = 5


@inlined
def _arc_box(ax, ay, rw, phi0, phi1):
    """(x_lo, x_hi, y_lo, y_hi) of the horizontal circle arc of radius rw about the axis from
    phi0 to phi1: its ends and every axis direction (k pi / 2) in between."""
    c0, s0 = math.cos(phi0), math.sin(phi0)
    c1, s1 = math.cos(phi1), math.sin(phi1)
    x_lo, x_hi = min(c0, c1), max(c0, c1)
    y_lo, y_hi = min(s0, s1), max(s0, s1)
    lo, hi = min(phi0, phi1), max(phi0, phi1)
    for k in range(4):
        a = 0.5 * math.pi * k
        a += 2.0 * math.pi * math.ceil((lo - a) / (2.0 * math.pi))
        if a <= hi:
            ca, sa = (1.0, 0.0) if k == 0 else (0.0, 1.0) if k == 1 else (
                (-1.0, 0.0) if k == 2 else (0.0, -1.0))
            x_lo, x_hi = min(x_lo, ca), max(x_hi, ca)
            y_lo, y_hi = min(y_lo, sa), max(y_hi, sa)
    return ax + rw * x_lo, ax + rw * x_hi, ay + rw * y_lo, ay + rw * y_hi


@inlined
def groove_step(
    ax,
    ay,
    rw,
    r,
    support,
    phi0,
    phi_end,
    end_kind,
    release_skip,
    released,
    n_released,
    centers,
    radii,
    grid_sizes,
    layout,
    head,
    next_in_cell,
):
    """First event of the downhill groove path from phi0 to phi_end (cylinder.groove_end's, of
    kind end_kind) of a sphere of radius r in the groove of the tube wall (axis (ax, ay), centre
    circle rw) and sphere `support`: (phi, kind, sphere hit or -1).

    A sphere of released[:n_released] (left at phi0) is searched past release_skip radians unless
    the path closes on it; the support itself is never an event.
    """
    cx, cy, cz = centers[support, 0], centers[support, 1], centers[support, 2]
    rs = r + radii[support]
    best, kind, who = phi_end, end_kind, -1
    s = cylinder.groove_floor_root(ax, ay, rw, cx, cy, cz, rs, 1.0, r, phi0, phi_end)
    if s < np.inf:
        best, kind = s, GROOVE_FLOOR
    sense = 1.0 if phi_end >= phi0 else -1.0
    x_lo, x_hi, y_lo, y_hi = _arc_box(ax, ay, rw, phi0, phi_end)
    _, _, z0, _ = cylinder.groove_point(ax, ay, rw, cx, cy, cz, rs, 1.0, phi0)
    _, _, z1, _ = cylinder.groove_point(ax, ay, rw, cx, cy, cz, rs, 1.0, phi_end)
    z_lo, z_hi = min(z0, z1), max(z0, z1)
    for c in range(grid_sizes.shape[0]):
        h = grid_sizes[c, CELL_SIZE]
        reach = r + grid_sizes[c, CLASS_RMAX]
        nx, ny, nz = layout[c, NX], layout[c, NY], layout[c, NZ]
        ix0 = cell_index(x_lo - reach, h, nx)
        ix1 = cell_index(x_hi + reach, h, nx)
        iy0 = cell_index(y_lo - reach, h, ny)
        iy1 = cell_index(y_hi + reach, h, ny)
        iz0 = cell_index(z_lo - reach, h, nz)
        iz1 = min(cell_index(z_hi + reach, h, nz), layout[c, NZ_ALLOC] - 1)
        for iz in range(iz0, iz1 + 1):
            for ix in range(ix0, ix1 + 1):
                base = layout[c, HEAD_START] + (iz * nx + ix) * ny
                for iy in range(iy0, iy1 + 1):
                    j = head[base + iy]
                    while j >= 0:
                        bx, by, bz = centers[j, 0], centers[j, 1], centers[j, 2]
                        rr = r + radii[j]
                        # Farther than rr from the path's bounding box: never touched on it.
                        gx = max(0.0, x_lo - bx, bx - x_hi)
                        gy = max(0.0, y_lo - by, by - y_hi)
                        gz = max(0.0, z_lo - bz, bz - z_hi)
                        # (Once a contact is found at phi0 nothing comes earlier; the search
                        # also needs a path of non-zero length to know its sense.)
                        if (j != support and best != phi0
                                and gx * gx + gy * gy + gz * gz < rr * rr):
                            skip = 0.0
                            for k in range(n_released):
                                if released[k] == j:
                                    skip = release_skip
                            s, exhausted = cylinder.groove_sphere_root(
                                ax, ay, rw, cx, cy, cz, rs, 1.0, bx, by, bz, rr, phi0, best,
                                1e-12 * rr, skip
                            )
                            if s < np.inf and sense * (s - phi0) <= sense * (best - phi0):
                                best = s
                                kind = GROOVE_SAFE_POINT if exhausted else GROOVE_CONTACT
                                who = -1 if exhausted else j
                        j = next_in_cell[j]
    return best, kind, who
