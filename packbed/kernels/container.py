"""The container's side walls: everything a motion model asks of a wall, for the box and the tube.

The deposition kernel (packbed.kernels.deposition) and packbed.kernels.verify reach the walls only
through the names below; a container is one module that provides them all, with these signatures.
The floor z = 0 and the height are common to every container and stay with the callers.

Kernel arrays, as packbed.container.Container.kernel_arrays() builds them: ``dims``, the
bounding box (lx, ly, height) that the grids cover (a tube of diameter D: (D, D, height)), and
the wall table ``wall_normals`` (N_WALLS, 3), ``wall_offsets`` (N_WALLS,). Row w is one of three
kinds, told apart by its offset (``wall_kind``): a plane n . p = o (n its inward unit normal,
o finite: the box's four walls), a vertical cylinder (o = CYLINDER, +inf, which no plane has; the
row holds its axis (ax, ay) and radius rt: the tube's one wall, row 0) or no wall (o = NO_WALL,
-inf, a zero row: its gap is +inf everywhere, so the loops over N_WALLS need no test; the tube's
rows 1 to 3). Every function branches on the kind (one comparison per call: docs/architecture.md,
"Adding a container", says why this and not a settle step per container), takes both tables, the
wall number w and scalars, and has one way out ("One rule for speed"); none is called with a row
of a table (a view costs reference counts).

- ``N_WALLS``; ``wall_id(w)`` / ``wall_index(cid)``: wall w's contact id WALL_ID_BASE - w, so
  that walls sit beside sphere indices (>= 0) and NO_SUPPORT (-1) in one support list.
- ``wall_gap(..., w, px, py, pz, r)``: distance between the sphere's surface and the wall.
- ``wall_normal(..., w, px, py, pz)``: unit normal from the wall to a centre p touching it (for a
  plane a constant; for a cylinder the radial direction at p).
- ``wall_arc_root(..., w, Q, rho, u, v, r, s_max, h_tol, skip)``: first s in [0, s_max] where the
  gap along the arc Q + rho (cos s u + sin s v) falls through zero, with entering_root's rules
  for h_tol and skip (inf if none). For a plane the gap is a sinusoid D + A cos s + B sin s; for
  a cylinder it is a trigonometric polynomial of degree 2 in s (a quartic in tan(s/2)).
- ``wall_reenters(..., w, Q, rho, u, v, r, skip)``: the arc starts touching wall w and curves
  into it, its gap's next zero before s = skip (a just-released wall the arc must not take).
- ``wall_parallel(..., w, px, py, pz, r, u, v)``: the arc's (u, v) made exactly parallel to a
  wall the sphere touches, when it runs along it within rounding (else returned unchanged).
- ``groove_axis(..., w, ox, oy, oz, px, py, pz)``: axis of the circle on which a centre p rolls
  in the groove of the sphere centred at o and wall w. Only a plane has one (its normal): against
  a cylinder the centre moves on a sphere-cylinder intersection curve, not a circle, and the
  motion model takes a second path type there (``wall_kind`` CYLINDER: the groove functions of
  packbed.kernels.cylinder; docs/model.md, "Containers").
- ``wall_cradles(..., w, px, py, cx, cy)``: whether a centre p touching wall w sits at the lowest
  point of its groove with the sphere centred at c (a rest on two supports held by the wall's
  curvature: only a cylinder has one, c beyond the axis on p's radial line).
- ``entry_point(rng, r, dims, wall_normals, wall_offsets)``: a uniform random (x, y) where a
  sphere of radius r fits (the same bounds as packbed.container's entry_bounds): over the
  rectangle inside the box, over the disc of radius rt - r in a tube.

Not yet behind it: kernels/inertial.py, which knows planes only (a tube is refused above the
kernels for that model), (the inertial settle step) reads the wall normals itself
for its contacts, its groove axis and its flight to a wall (sliding's plane_touch_time), and
calls wall_arc_coefficients; those should become wall_normal, groove_axis and wall_arc_root,
and the flight a function of this interface that it does not have yet (a parabola's first
contact with the wall).
"""

import math

import numpy as np

from packbed.kernels import cylinder
from packbed.kernels.geometry import entering_root
from packbed.kernels.jit import kernel

N_WALLS = 4
# Kinds of a row of the wall table (wall_kind), read from its offset.
WALL_PLANE = 0
WALL_CYLINDER = 1
WALL_NONE = 2
CYLINDER = np.inf  # the offset of a cylinder's row
NO_WALL = -np.inf  # the offset of an unused row
WALL_ID_BASE = -2  # wall w has contact id WALL_ID_BASE - w (packbed.container.BOX_WALLS names them)
NO_SUPPORT = -1
# An arc is made parallel to a wall the sphere touches (gap within WALL_SNAP_GAP radii) when its
# plane is within rounding of being parallel: |n . u| <= WALL_SNAP_U and |n . v| <= WALL_SNAP_V.
WALL_SNAP_GAP = 1e-9
WALL_SNAP_U = 1e-12
WALL_SNAP_V = 1e-6


def box_walls(lx, ly):
    """Inward normals (4, 3) and offsets (4,) of the walls x=0, x=Lx, y=0, y=Ly."""
    normals = np.array(
        [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]], dtype=np.float64
    )
    offsets = np.array([0.0, -lx, 0.0, -ly], dtype=np.float64)
    return normals, offsets


def tube_walls(ax, ay, rt):
    """The wall table of a vertical tube of axis (ax, ay) and radius rt: row 0 the cylinder,
    the other rows no wall."""
    normals = np.zeros((N_WALLS, 3), dtype=np.float64)
    offsets = np.full(N_WALLS, NO_WALL, dtype=np.float64)
    normals[0] = ax, ay, rt
    offsets[0] = CYLINDER
    return normals, offsets


@kernel
def wall_kind(wall_normals, wall_offsets, w):
    """WALL_PLANE, WALL_CYLINDER or WALL_NONE: what row w of the wall table holds."""
    o = wall_offsets[w]
    return WALL_CYLINDER if o == CYLINDER else WALL_NONE if o == NO_WALL else WALL_PLANE


@kernel
def wall_id(w):
    """Contact id of wall number w."""
    return WALL_ID_BASE - w


@kernel
def wall_index(contact_id):
    """Wall number of a (negative) wall contact id."""
    return WALL_ID_BASE - contact_id


@kernel
def wall_gap(wall_normals, wall_offsets, w, px, py, pz, r):
    """Distance between a sphere's surface and wall w (negative when it crosses the wall; +inf
    for no wall)."""
    if wall_offsets[w] == CYLINDER:
        gap = cylinder.tube_gap(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2], px, py,
                                r)
    else:
        gap = (wall_normals[w, 0] * px + wall_normals[w, 1] * py + wall_normals[w, 2] * pz
               - wall_offsets[w] - r)
    return gap


@kernel
def wall_normal(wall_normals, wall_offsets, w, px, py, pz):
    """Unit normal of wall w towards a centre at p touching it: a plane's inward normal, the
    same at every p; a cylinder's radial direction towards the axis at p."""
    nx, ny, nz = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
    if wall_offsets[w] == CYLINDER:
        nx, ny, nz = cylinder.tube_normal(nx, ny, px, py)
    return nx, ny, nz


@kernel
def wall_arc_coefficients(wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz,
                          r):
    """(D, A, B) of a plane's gap D + A cos s + B sin s along the arc Q + rho (cos s u + sin s v)
    (the box's own; callers use wall_arc_root and wall_reenters)."""
    nx, ny, nz = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
    D = nx * qx + ny * qy + nz * qz - wall_offsets[w] - r
    A = rho * (nx * ux + ny * uy + nz * uz)
    B = rho * (nx * vx + ny * vy + nz * vz)
    return D, A, B


@kernel
def wall_arc_root(wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r,
                  s_max, h_tol, skip):
    """First s in [0, s_max] where the gap to wall w along the arc falls through zero, else inf
    (entering_root's rules for h_tol and skip): for a plane the root of a sinusoid, for a
    cylinder that of a quartic in tan(s/2) (cylinder.tube_arc_root)."""
    if wall_offsets[w] == CYLINDER:
        s = cylinder.tube_arc_root(
            wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2] - r, qx, qy, rho, ux, uy,
            vx, vy, 0.0, s_max, h_tol, skip
        )
    else:
        D, A, B = wall_arc_coefficients(
            wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r
        )
        s = entering_root(D, A, B, s_max, h_tol, skip)
    return s


@kernel
def wall_reenters(wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r,
                  skip):
    """Whether the arc starts touching wall w (within 1e-9 r) and curves into it (h''(0) < 0)
    with the gap's next zero before s = skip: 2 atan2(B, A) for a plane; for a cylinder that of
    the overlap F(s) = |p_xy - axis|^2 - rw^2 to second order, -2 F'(0) / F''(0)."""
    if wall_offsets[w] == CYLINDER:
        rw = wall_normals[w, 2] - r
        _, a1, b1, a2, b2 = cylinder.tube_arc_coefficients(
            wall_normals[w, 0], wall_normals[w, 1], rw, qx, qy, rho, ux, uy, vx, vy
        )
        touching = abs(cylinder.tube_gap(wall_normals[w, 0], wall_normals[w, 1],
                                         wall_normals[w, 2], qx + rho * ux, qy + rho * uy, r))
        curve = -a1 - 4.0 * a2  # F''(0)
        reenters = touching <= 1e-9 * r and curve > 0.0 and -2.0 * (b1 + 2.0 * b2) < skip * curve
    else:
        D, A, B = wall_arc_coefficients(
            wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r
        )
        reenters = abs(D + A) <= 1e-9 * r and A > 0.0 and 2.0 * math.atan2(B, A) < skip
    return reenters


@kernel
def wall_parallel(wall_normals, wall_offsets, w, px, py, pz, r, ux, uy, uz, vx, vy, vz):
    """(u, v) of an arc from p made exactly parallel to wall w when the sphere touches it (gap
    within WALL_SNAP_GAP r) and the arc's plane is parallel to it within rounding (WALL_SNAP_U,
    WALL_SNAP_V); else unchanged. A drift of the direction by 1e-10 would otherwise count as
    closing on the wall at s = 0, for ever. A cylinder has no such arc but the horizontal circle
    about its axis, which the groove path follows instead: unchanged (as for no wall, whose gap
    is +inf)."""
    gap = wall_gap(wall_normals, wall_offsets, w, px, py, pz, r)
    if wall_offsets[w] == CYLINDER:
        gap = np.inf
    nx, ny, nz = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
    nu = nx * ux + ny * uy + nz * uz
    nv = nx * vx + ny * vy + nz * vz
    if (abs(gap) <= WALL_SNAP_GAP * r and (nu != 0.0 or nv != 0.0) and abs(nu) <= WALL_SNAP_U
            and abs(nv) <= WALL_SNAP_V):
        ux, uy, uz = ux - nu * nx, uy - nu * ny, uz - nu * nz
        un = math.sqrt(ux**2 + uy**2 + uz**2)
        ux, uy, uz = ux / un, uy / un, uz / un
        vx, vy, vz = vx - nv * nx, vy - nv * ny, vz - nv * nz
        uv = ux * vx + uy * vy + uz * vz
        vx, vy, vz = vx - uv * ux, vy - uv * uy, vz - uv * uz
        vn = math.sqrt(vx**2 + vy**2 + vz**2)
        vx, vy, vz = vx / vn, vy / vn, vz / vn
    return ux, uy, uz, vx, vy, vz


@kernel
def groove_axis(wall_normals, wall_offsets, w, ox, oy, oz, px, py, pz):
    """Axis of the circle a centre p rolls on in the groove of the sphere at o and wall w: for a
    plane its normal (a curved wall has no such circle; see the module's docstring)."""
    return wall_normal(wall_normals, wall_offsets, w, px, py, pz)


@kernel
def wall_cradles(wall_normals, wall_offsets, w, px, py, cx, cy):
    """Whether a centre p touching wall w is at the lowest point of its groove with the sphere
    centred at c: for a cylinder, c on p's radial line beyond the axis (p - axis and c - axis
    antiparallel to within 1e-9); a plane's groove is a circle whose lowest point is never a
    rest on two supports (False)."""
    ax, ay = wall_normals[w, 0], wall_normals[w, 1]
    ex, ey = px - ax, py - ay
    fx, fy = cx - ax, cy - ay
    cross = ex * fy - ey * fx
    dot = ex * fx + ey * fy
    scale = math.sqrt((ex * ex + ey * ey) * (fx * fx + fy * fy))
    return wall_offsets[w] == CYLINDER and (dot <= 0.0 and abs(cross) <= 1e-9 * scale)


@kernel
def entry_point(rng, r, dims, wall_normals, wall_offsets):
    """Uniformly random (x, y) of a sphere entering at the top, inside the side walls: over the
    rectangle [r, lx - r] x [r, ly - r] of the box (x first), over the disc of radius rt - r in
    a tube (cylinder.tube_entry_point: radius first)."""
    if wall_offsets[0] == CYLINDER:
        x, y = cylinder.tube_entry_point(rng, wall_normals[0, 0], wall_normals[0, 1],
                                         wall_normals[0, 2], r)
    else:
        x = r + (dims[0] - 2.0 * r) * rng.random()
        y = r + (dims[1] - 2.0 * r) * rng.random()
    return x, y
