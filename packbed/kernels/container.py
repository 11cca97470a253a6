"""The container's side walls: everything a motion model asks of a wall, for the box and the tube.

The deposition kernel (packbed.kernels.deposition) and packbed.kernels.verify reach the walls only
through the names below. The floor z = 0 and the height are common to every container and stay
with the callers.

Kernel arrays, as packbed.container.Container.kernel_arrays() builds them: ``dims``, the
bounding box (lx, ly, height) that the grids cover (a tube of diameter D: (D, D, height)), and
the wall table ``wall_normals`` (N_WALLS, 3), ``wall_offsets`` (N_WALLS,). Row w is one of three
kinds (``row_kind``): a plane n . p = o (n its inward unit normal, o finite: the box's four
walls); a vertical cylinder, only in row CURVED_ROW (o = NO_PLANE, -inf, and the row holds its
axis (ax, ay) and radius rt > 0: the tube's one wall); or no wall (o = NO_PLANE, a zero row: the
tube's other rows). A row whose offset is NO_PLANE has a plane gap of +inf everywhere, so the
plane formulas (the sinusoid's root, the parallel snap) need no branch: the box's hot loops are
main's, and the cylinder's quartic is solved once, for CURVED_ROW, after them.

Two layers (docs/architecture.md, "One rule for speed" and "Adding a container"):
- Row functions, on the per-sphere path: the row as four scalars (nx, ny, nz, o) read by the
  caller from the table, so that no array enters a call (a table or a row of it costs reference
  counts wherever LLVM declines to inline), and numba inlines them (``inlined``):
  - ``row_kind(nz, o)``: WALL_PLANE, WALL_CYLINDER or WALL_NONE.
  - ``row_gap(.., px, py, pz, r)``: distance between the sphere's surface and the wall (+inf for
    no wall).
  - ``row_normal(.., px, py, pz)``: unit normal from the wall to a centre p touching it (for a
    plane a constant, also the axis of the groove circle of a plane and a sphere; for a cylinder
    the radial direction at p).
  - ``plane_arc_root(.., Q, rho, u, v, r, s_max, h_tol, skip)`` and ``curved_arc_root(.., qx, qy,
    rho, ux, uy, vx, vy, r, s_max, h_tol, skip)``: first s in [0, s_max] where the gap along the
    arc Q + rho (cos s u + sin s v) falls through zero, with entering_root's rules for h_tol and
    skip (inf if none, and inf for a row of the other kind). For a plane the gap is a sinusoid
    D + A cos s + B sin s (``plane_arc_coefficients``); for a cylinder a trigonometric polynomial
    of degree 2 in s (a quartic in tan(s/2)).
  - ``row_reenters(.., Q, rho, u, v, r, skip)``: the arc starts touching the wall and curves
    into it, its gap's next zero before s = skip (a just-released wall the arc must not take).
  - ``row_parallel(.., px, py, pz, r, u, v)``: the arc's (u, v) made exactly parallel to a plane
    the sphere touches, when it runs along it within rounding (else returned unchanged).
  - ``row_cradles(.., px, py, cx, cy)``: whether a centre p touching the wall sits at the lowest
    point of its groove with the sphere centred at c (a rest on two supports held by the wall's
    curvature: only a cylinder has one, c beyond the axis on p's radial line).
  Against a cylinder and one sphere the centre moves on a sphere-cylinder intersection curve, not
  a circle: the motion model takes a second path type there (packbed.kernels.groove and the
  groove functions of packbed.kernels.cylinder; docs/model.md, "Containers").
- Table functions ``wall_gap``, ``wall_normal``, ``wall_arc_coefficients``, ``wall_arc_root``,
  ``wall_reenters``, ``wall_parallel``, ``wall_cradles`` (..., the table, w, ...): row w read and
  passed to its row function, for callers off the quasi-static per-sphere path (verify, the
  inertial settle step, the tests).
- ``N_WALLS``; ``wall_id(w)`` / ``wall_index(cid)``: wall w's contact id WALL_ID_BASE - w, so
  that walls sit beside sphere indices (>= 0) and NO_SUPPORT (-1) in one support list.
- ``entry_point(rng, r, dims, wall_normals, wall_offsets)``: a uniform random (x, y) where a
  sphere of radius r fits (the same bounds as packbed.container's entry_bounds): over the
  rectangle inside the box, over the disc of radius rt - r in a tube.

Not yet behind it: kernels/inertial.py, which knows planes only (a tube is refused above the
kernels for that model): it reads the wall normals itself for its contacts, its groove axis and
its flight to a wall (sliding's plane_touch_time), and calls wall_arc_coefficients; those should
become the row functions, and the flight a function of this interface that it does not have yet
(a parabola's first contact with the wall).
"""

import math

import numpy as np

from packbed.kernels import cylinder
from packbed.kernels.geometry import entering_root
from packbed.kernels.jit import inlined, kernel

N_WALLS = 4
# Kinds of a row of the wall table (row_kind).
WALL_PLANE = 0
WALL_CYLINDER = 1
WALL_NONE = 2
# The offset of a row that is no plane: its plane gap is +inf everywhere. Such a row is a
# cylinder when its third entry (the radius) is positive, else no wall (a zero row).
NO_PLANE = -np.inf
# The one row that may hold a cylinder (the tube's wall, contact id WALL_ID_BASE).
CURVED_ROW = 0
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
    """The wall table of a vertical tube of axis (ax, ay) and radius rt: row CURVED_ROW the
    cylinder, the other rows no wall."""
    normals = np.zeros((N_WALLS, 3), dtype=np.float64)
    offsets = np.full(N_WALLS, NO_PLANE, dtype=np.float64)
    normals[CURVED_ROW] = ax, ay, rt
    return normals, offsets


# The row functions: one row of the wall table as its four scalars (nx, ny, nz, o). Numba inlines
# them; they take no array, so they cost the caller no reference counts.


@inlined
def row_kind(nz, o):
    """WALL_PLANE, WALL_CYLINDER or WALL_NONE: what the row (.., nz, o) holds."""
    return WALL_PLANE if o != NO_PLANE else WALL_CYLINDER if nz > 0.0 else WALL_NONE


@inlined
def row_gap(nx, ny, nz, o, px, py, pz, r):
    """Distance between a sphere's surface and the row's wall (negative when it crosses it; +inf
    for no wall)."""
    gap = nx * px + ny * py + nz * pz - o - r
    if o == NO_PLANE and nz > 0.0:
        gap = cylinder.tube_gap(nx, ny, nz, px, py, r)
    return gap


@inlined
def row_normal(nx, ny, nz, o, px, py, pz):
    """Unit normal of the row's wall towards a centre at p touching it: a plane's inward normal,
    the same at every p; a cylinder's radial direction towards the axis at p."""
    if o == NO_PLANE and nz > 0.0:
        nx, ny, nz = cylinder.tube_normal(nx, ny, px, py)
    return nx, ny, nz


@inlined
def plane_arc_coefficients(nx, ny, nz, o, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r):
    """(D, A, B) of a plane's gap D + A cos s + B sin s along the arc Q + rho (cos s u + sin s v)
    (D = +inf for a row that is no plane)."""
    D = nx * qx + ny * qy + nz * qz - o - r
    A = rho * (nx * ux + ny * uy + nz * uz)
    B = rho * (nx * vx + ny * vy + nz * vz)
    return D, A, B


@inlined
def plane_arc_root(nx, ny, nz, o, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r, s_max, h_tol,
                   skip):
    """First s in [0, s_max] where a plane's gap along the arc falls through zero (the root of a
    sinusoid, entering_root's rules for h_tol and skip), else inf: inf for a row that is no
    plane (its gap +inf)."""
    D, A, B = plane_arc_coefficients(nx, ny, nz, o, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r)
    return entering_root(D, A, B, s_max, h_tol, skip)


@inlined
def curved_arc_root(nx, ny, nz, o, qx, qy, rho, ux, uy, vx, vy, r, s_max, h_tol, skip):
    """First s in [0, s_max] where a cylinder's gap along the arc falls through zero (a quartic
    in tan(s/2): cylinder.tube_arc_root, entering_root's rules for h_tol and skip), else inf:
    inf for a row that is no cylinder."""
    s = np.inf
    if o == NO_PLANE and nz > 0.0:
        s = cylinder.tube_arc_root(nx, ny, nz - r, qx, qy, rho, ux, uy, vx, vy, 0.0, s_max, h_tol,
                                   skip)
    return s


@inlined
def row_reenters(nx, ny, nz, o, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r, skip):
    """Whether the arc starts touching the row's wall (within 1e-9 r) and curves into it
    (h''(0) < 0) with the gap's next zero before s = skip: 2 atan2(B, A) for a plane; for a
    cylinder that of the overlap F(s) = |p_xy - axis|^2 - rw^2 to second order, -2 F'(0) / F''(0)
    (never for no wall: its D is +inf)."""
    D, A, B = plane_arc_coefficients(nx, ny, nz, o, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r)
    reenters = abs(D + A) <= 1e-9 * r and A > 0.0 and 2.0 * math.atan2(B, A) < skip
    if o == NO_PLANE and nz > 0.0:
        _, a1, b1, a2, b2 = cylinder.tube_arc_coefficients(nx, ny, nz - r, qx, qy, rho, ux, uy,
                                                           vx, vy)
        touching = abs(cylinder.tube_gap(nx, ny, nz, qx + rho * ux, qy + rho * uy, r))
        curve = -a1 - 4.0 * a2  # F''(0)
        reenters = touching <= 1e-9 * r and curve > 0.0 and -2.0 * (b1 + 2.0 * b2) < skip * curve
    return reenters


@inlined
def row_parallel(nx, ny, nz, o, px, py, pz, r, ux, uy, uz, vx, vy, vz):
    """(u, v) of an arc from p made exactly parallel to the row's plane when the sphere touches
    it (gap within WALL_SNAP_GAP r) and the arc's plane is parallel to it within rounding
    (WALL_SNAP_U, WALL_SNAP_V); else unchanged. A drift of the direction by 1e-10 would otherwise
    count as closing on the wall at s = 0, for ever. A row that is no plane leaves it unchanged
    (its plane gap is +inf): a cylinder has no such arc but the horizontal circle about its
    axis, which the groove path follows instead."""
    gap = nx * px + ny * py + nz * pz - o - r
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


@inlined
def row_cradles(nx, ny, nz, o, px, py, cx, cy):
    """Whether a centre p touching the row's wall is at the lowest point of its groove with the
    sphere centred at c: for a cylinder, c on p's radial line beyond the axis (p - axis and
    c - axis antiparallel to within 1e-9); a plane's groove is a circle whose lowest point is
    never a rest on two supports (False)."""
    ex, ey = px - nx, py - ny
    fx, fy = cx - nx, cy - ny
    cross = ex * fy - ey * fx
    dot = ex * fx + ey * fy
    scale = math.sqrt((ex * ex + ey * ey) * (fx * fx + fy * fy))
    return o == NO_PLANE and nz > 0.0 and (dot <= 0.0 and abs(cross) <= 1e-9 * scale)


@kernel
def wall_id(w):
    """Contact id of wall number w."""
    return WALL_ID_BASE - w


@kernel
def wall_index(contact_id):
    """Wall number of a (negative) wall contact id."""
    return WALL_ID_BASE - contact_id


# The table functions: row w of the table read and passed to its row function, for callers off
# the per-sphere path of the quasi-static kernel (packbed.kernels.verify, the inertial settle
# step, the tests).


@kernel
def wall_gap(wall_normals, wall_offsets, w, px, py, pz, r):
    """row_gap of wall w."""
    return row_gap(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2], wall_offsets[w],
                   px, py, pz, r)


@kernel
def wall_normal(wall_normals, wall_offsets, w, px, py, pz):
    """row_normal of wall w."""
    return row_normal(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2],
                      wall_offsets[w], px, py, pz)


@kernel
def wall_arc_coefficients(wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz,
                          r):
    """plane_arc_coefficients of wall w (a plane of the box)."""
    return plane_arc_coefficients(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2],
                                  wall_offsets[w], qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r)


@kernel
def wall_arc_root(wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r,
                  s_max, h_tol, skip):
    """First s in [0, s_max] where the gap to wall w along the arc falls through zero, else inf:
    the least of plane_arc_root and curved_arc_root (each inf for the other kind)."""
    nx, ny, nz, o = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2], wall_offsets[w]
    return min(
        plane_arc_root(nx, ny, nz, o, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r, s_max, h_tol,
                       skip),
        curved_arc_root(nx, ny, nz, o, qx, qy, rho, ux, uy, vx, vy, r, s_max, h_tol, skip),
    )


@kernel
def wall_reenters(wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r,
                  skip):
    """row_reenters of wall w."""
    return row_reenters(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2],
                        wall_offsets[w], qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r, skip)


@kernel
def wall_parallel(wall_normals, wall_offsets, w, px, py, pz, r, ux, uy, uz, vx, vy, vz):
    """row_parallel of wall w."""
    return row_parallel(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2],
                        wall_offsets[w], px, py, pz, r, ux, uy, uz, vx, vy, vz)


@kernel
def wall_cradles(wall_normals, wall_offsets, w, px, py, cx, cy):
    """row_cradles of wall w."""
    return row_cradles(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2],
                       wall_offsets[w], px, py, cx, cy)


@kernel
def entry_point(rng, r, dims, wall_normals, wall_offsets):
    """Uniformly random (x, y) of a sphere entering at the top, inside the side walls: over the
    rectangle [r, lx - r] x [r, ly - r] of the box (x first), over the disc of radius rt - r in
    a tube (cylinder.tube_entry_point: radius first)."""
    w = CURVED_ROW
    nx, ny, nz = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
    if row_kind(nz, wall_offsets[w]) == WALL_CYLINDER:
        x, y = cylinder.tube_entry_point(rng, nx, ny, nz, r)
    else:
        x = r + (dims[0] - 2.0 * r) * rng.random()
        y = r + (dims[1] - 2.0 * r) * rng.random()
    return x, y
