"""The quasi-static motion model: one sphere moved exactly from event to event to its rest.

(packbed.kernels.filling draws the spheres and calls settle_sphere for each.)

A sphere enters above the bed at a random (x, y) and falls. At every new contact the adhesion test
is made; if it does not stick, the support problem (packbed.kernels.geometry.solve_supports) says
which contacts carry it and it moves on quasi-statically: free fall, rolling on one support (an arc
of a great circle in the vertical plane), or rolling in the groove of two (an arc about the axis
through them). The next event along each path (a new contact, a support whose normal force falls
to zero, the floor) is the first root of a sinusoid, so no overlap is ever made and then corrected.
It stops on the floor, when it sticks, or in a stable position on three supports.
"""

import math

import numpy as np

from packbed.kernels.adhesion import adhesion_coefficient, sticks
from packbed.kernels.container import (
    N_WALLS,
    NO_SUPPORT,
    groove_axis,
    wall_arc_root,
    wall_gap,
    wall_normal,
    wall_parallel,
    wall_reenters,
)
from packbed.kernels.container import wall_id as _wall_id
from packbed.kernels.container import wall_index as _wall_index
from packbed.kernels.geometry import (
    DELTA_TOL,
    FREE_FALL,
    MAX_CONTACTS,
    REST,
    TWO_PI,
    entering_root,
    lowest_point_angle,
    may_enter,
    solve_supports,
    subset_bit,
)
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

# Final state of a sphere (Packing.status).
ON_BOTTOM = 0
STUCK = 1
RESTED = 2
FAILED = -1
_MOVING = -2  # settle_sphere's state while the sphere still moves

# Counters filled by deposit() (indices into its counters array).
COUNT_EVENTS = 0
COUNT_RANDOM_TIES = 1
COUNT_DEGENERATE_SOLVES = 2
COUNT_FAILED_SPHERE = 3
COUNT_BLOCKED_ARCS = 4
COUNT_LEVEL_SNAPS = 5
N_COUNTERS = 6
# Arcs found blocked at one point (second-order re-entry) before the sphere gives up.
MAX_BLOCKED = 6

# The default event budget of one sphere: one that has not come to rest after this many events
# is a failure (an engine defect; none is known in the stress campaign of docs/performance.md).
MAX_EVENTS_PER_SPHERE = 10_000
# A sphere left with no admissible motion at most FLOOR_SNAP times (its radius plus that of its
# largest support) above the floor or the equator of a sphere it touches is lowered to it, when
# that closes no contact by more than FLOOR_SNAP_OVERLAP of its radius (see settle_sphere).
FLOOR_SNAP = 1e-7
FLOOR_SNAP_OVERLAP = 1e-11
# A side wall within WALL_TOUCH radii of a sphere touches it (see settle_sphere's rejoin).
WALL_TOUCH = 1e-12

# Roots of a just-released support closer than this (radians or diameters) to the start of the
# next path are the release point itself, not a new touch.
RELEASE_SKIP = 1e-9

_EVENT_LOWEST = 0
_EVENT_BOTTOM = 1
_EVENT_CONTACT = 2
_EVENT_RELEASE = 3


@kernel
def _contact_normal(cid, px, py, pz, centers, wall_normals, wall_offsets, out, row):
    """Unit normal of contact cid, pointing from the support to the moving centre, into
    out[row] (a row index rather than a view: a view costs reference counting per call)."""
    if cid >= 0:
        dx = px - centers[cid, 0]
        dy = py - centers[cid, 1]
        dz = pz - centers[cid, 2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        out[row, 0] = dx / d
        out[row, 1] = dy / d
        out[row, 2] = dz / d
    else:
        out[row, 0], out[row, 1], out[row, 2] = wall_normal(
            wall_normals, wall_offsets, _wall_index(cid), px, py, pz
        )


@kernel
def _member(cid, ids, count):
    for k in range(count):  # noqa: SIM110 (numba compiles no generator inside any())
        if ids[k] == cid:
            return True
    return False


@kernel
def _add_released(cid, released, count):
    """Append a contact to the released list (once; the oldest entry goes when it is full)."""
    if _member(cid, released, count):
        return count
    if count == released.size:
        for k in range(count - 1):
            released[k] = released[k + 1]
        count -= 1
    released[count] = cid
    return count + 1


@inlined
def _remove(cid, ids, count):
    """Remove a contact id from a list; returns the new length."""
    kept = 0
    for k in range(count):
        if ids[k] != cid:
            ids[kept] = ids[k]
            kept += 1
    return kept


@kernel
def _start_height(px, py, r, grid_sizes, layout, column_top):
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
def _fall_event(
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
                        if h2 > 0.0 and not _member(j, touching, n_touching):
                            z_touch = centers[j, 2] + math.sqrt(h2)
                            t = pz - z_touch
                            ok = t >= skip if _member(j, released, n_released) else t >= -1e-12 * rr
                            if ok and t < best_t:
                                best_t = max(t, 0.0)
                                best_z = min(z_touch, pz)
                                best = j
                        j = next_in_cell[j]
            iz -= 1
    return best_z, best


@kernel
def _sphere_arc_coefficients(qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, cx, cy, cz, rr):
    """(D, A, B) of |p(s) - c|^2 - rr^2 = D + A cos s + B sin s along p(s) = Q + rho (cos s u +
    sin s v), for a sphere centred at c at contact distance rr."""
    dx = qx - cx
    dy = qy - cy
    dz = qz - cz
    D = dx * dx + dy * dy + dz * dz + rho * rho - rr * rr
    A = 2.0 * rho * (ux * dx + uy * dy + uz * dz)
    B = 2.0 * rho * (vx * dx + vy * dy + vz * dz)
    return D, A, B


@kernel
def _arc_extent(q, rho, uk, vk, c0, n0, c1, n1):
    """Range (lo, hi) of one coordinate q + rho (cos s uk + sin s vk) over an arc piece [s0, s1]
    of at most half a turn, given the cosines and sines of its ends: an interior extreme exists
    where the slope changes sign."""
    a = q + rho * (c0 * uk + n0 * vk)
    b = q + rho * (c1 * uk + n1 * vk)
    lo = min(a, b)
    hi = max(a, b)
    slope0 = vk * c0 - uk * n0
    slope1 = vk * c1 - uk * n1
    if slope0 > 0.0 and slope1 < 0.0:
        hi = q + rho * math.sqrt(uk * uk + vk * vk)
    elif slope0 < 0.0 and slope1 > 0.0:
        lo = q - rho * math.sqrt(uk * uk + vk * vk)
    return lo, hi


@inlined
def _arc_sphere_event(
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
        x_lo, x_hi = _arc_extent(qx, rho, ux, vx, c0, n0, c1, n1)
        y_lo, y_hi = _arc_extent(qy, rho, uy, vy, c0, n0, c1, n1)
        z_lo, z_hi = _arc_extent(qz, rho, uz, vz, c0, n0, c1, n1)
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
                            D, A, B = _sphere_arc_coefficients(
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
                                skip = RELEASE_SKIP if _member(j, released, n_released) else 0.0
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


@kernel
def _normal_z_terms(qz, rho, px, py, pz, cx, cy, cz):
    """(alpha, beta) with the vertical component of the contact normal of a sphere support
    centred at c equal to alpha + beta (cos s u_z + sin s v_z) along the arc through p."""
    dist = math.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2)
    return (qz - cz) / dist, rho / dist


@kernel
def _groove_release_coefficients(cos_gamma, uz, vz, alpha_k, beta_k, alpha_o, beta_o):
    """(D, A, B) of the normal force on support k of a groove with support o along the arc.

    The force is proportional (by a positive factor) to n_k,z - cos(gamma) n_o,z, with
    cos(gamma) = n_k . n_o constant on the groove circle; each n_z is alpha + beta times the
    arc's unit height (see _normal_z_terms; alpha = beta = 0 for a wall).
    """
    b = beta_k - cos_gamma * beta_o
    return alpha_k - cos_gamma * alpha_o, b * uz, b * vz


@inlined
def _tie_direction(m, ux, uy, uz, ax, ay, az, tx, ty, tz, draw):
    """Direction (vx, vy, vz, decided) out of an unstable equilibrium (gravity balanced by one or
    two supports), for the arc of unit start vector u (and groove axis a when m = 2).

    On the top of a support (m = 1) or of a groove circle (m = 2) the sphere leaves towards the
    contacts that carry no load (t: the sum of their normals; e.g. a wall whose plane holds all
    three centres), as the least perturbation would make it. When t does not decide (decided is
    False) the direction comes from draw, a uniform random number in [0, 1): the caller draws it
    only then, so the random stream is the same as if it were drawn here.
    """
    if m == 1:
        dot = tx * ux + ty * uy + tz * uz
        tx -= dot * ux
        ty -= dot * uy
        tz -= dot * uz
        norm = math.sqrt(tx * tx + ty * ty + tz * tz)
        decided = norm > 1e-9
        if not decided:
            phi = TWO_PI * draw
            tx, ty, tz = math.cos(phi), math.sin(phi), 0.0
            dot = tx * ux + ty * uy
            tx -= dot * ux
            ty -= dot * uy
            tz -= dot * uz
            norm = math.sqrt(tx * tx + ty * ty + tz * tz)
        vx, vy, vz = tx / norm, ty / norm, tz / norm
    else:
        # Groove: the tangent is axis x u, up to sign.
        wx = ay * uz - az * uy
        wy = az * ux - ax * uz
        wz = ax * uy - ay * ux
        proj = tx * wx + ty * wy + tz * wz
        decided = abs(proj) > 1e-9
        sign = 1.0
        if not decided:
            if draw < 0.5:
                sign = -1.0
        elif proj < 0.0:
            sign = -1.0
        vx, vy, vz = sign * wx, sign * wy, sign * wz
    return vx, vy, vz, decided


@kernel
def _blocking_release(
    qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r, released, n_released, centers, radii, wall_normals,
    wall_offsets
):
    """A support released at this point that the new arc runs straight back into, or NO_SUPPORT.

    The support problem is first order: a released support that the motion leaves at a rate
    within the separation tolerance (it grazes it) is still entered at second order when the arc
    curves towards it (h''(0) < 0) and the gap's next zero comes within RELEASE_SKIP, where the
    event search takes it for the release point itself: such an arc must not be taken.
    h(s) = D + A cos s + B sin s is the gap along the arc, about 0 at s = 0.
    """
    for k in range(n_released):
        cid = released[k]
        if cid >= 0:
            rr = r + radii[cid]
            D, A, B = _sphere_arc_coefficients(
                qx, qy, qz, rho, ux, uy, uz, vx, vy, vz,
                centers[cid, 0], centers[cid, 1], centers[cid, 2], rr
            )
            reenters = (
                abs(D + A) <= 1e-9 * rr * rr and A > 0.0 and 2.0 * math.atan2(B, A) < RELEASE_SKIP
            )
        else:
            reenters = wall_reenters(
                wall_normals, wall_offsets, _wall_index(cid), qx, qy, qz, rho, ux, uy, uz, vx, vy,
                vz, r, RELEASE_SKIP
            )
        if reenters:
            return cid
    return NO_SUPPORT


@inlined
def _forbidden_mask(blocked, n_blocked, contacts, n_contacts):
    """solve_supports' mask of the blocked subsets (pairs of contact ids) among the contacts."""
    mask = 0
    for f in range(n_blocked):
        ia = -1
        ib = -1
        for a in range(n_contacts):
            if contacts[a] == blocked[f, 0]:
                ia = a
            elif contacts[a] == blocked[f, 1]:
                ib = a
        if ia < 0:
            continue
        if blocked[f, 1] == NO_SUPPORT:
            mask |= subset_bit(ia, -1)
        elif ib >= 0:
            mask |= subset_bit(min(ia, ib), max(ia, ib))
    return mask


@kernel
def make_workspace():
    """Scratch arrays for settle_sphere, allocated once per deposition run (not per sphere)."""
    return (
        np.empty(MAX_CONTACTS, dtype=np.int64),
        np.empty(2 * MAX_CONTACTS, dtype=np.int64),
        np.empty(3, dtype=np.int64),
        np.empty(3, dtype=np.int64),
        np.empty((MAX_CONTACTS, 3)),
        np.empty((2 * MAX_CONTACTS, 3)),
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.zeros(3),
        np.empty((MAX_BLOCKED, 2), dtype=np.int64),
    )


@kernel
def settle_sphere(
    rng,
    r,
    px,
    py,
    pz,
    centers,
    radii,
    adhesion,
    box,
    wall_normals,
    wall_offsets,
    grid_sizes,
    layout,
    head,
    next_in_cell,
    final,
    supports,
    counters,
    workspace,
    max_events,
):
    """Move one sphere of radius r from (px, py, pz) to its final place.

    Writes the final centre into final[:3] and its supports (contact ids, NO_SUPPORT when unused)
    into supports[:3]; returns ON_BOTTOM, STUCK, RESTED or FAILED (not at rest within max_events
    events).
    workspace comes from make_workspace(). `released` holds the contacts left (force zero) at
    the current point: kept until the sphere has moved away, so that a root at the very point where
    one was left is not taken for a new touch, and so that ties are broken away from all of them.
    """
    (contacts, released, active, kept, normals, released_normals, Q, u, v, axis, blocked) = (
        workspace
    )
    n_blocked = 0  # subsets found blocked at the current point
    n_contacts = 0
    n_released = 0
    for k in range(3):
        supports[k] = NO_SUPPORT
    pending = -1  # a contact just touched, still to pass the adhesion test
    rejoin = False  # pending was touched without moving from where contacts were released
    # One way out of the event loop (no return or break inside it), so that numba can prune the
    # reference counts of the array arguments: state leaves _MOVING when the sphere stops.
    state = _MOVING
    n_events = 0
    while state == _MOVING and n_events < max_events:
        n_events += 1
        counters[COUNT_EVENTS] += 1
        if pending != -1:
            _contact_normal(pending, px, py, pz, centers, wall_normals, wall_offsets, normals, 0)
            k = adhesion_coefficient(r, pending, radii, adhesion)
            if sticks(k, normals[0, 2]):
                supports[0] = pending
                n_sup = 1
                for a in range(n_contacts):
                    if contacts[a] != pending and n_sup < 3:
                        supports[n_sup] = contacts[a]
                        n_sup += 1
                state = STUCK
                continue
            pending = -1
            # The sphere touched the new contact where it had just left others (a pocket of four
            # or more spheres touching at one point), or without moving at all: the contacts it
            # left still touch it, and so may side walls it never met as events (a sphere as
            # wide as the box on top of another). The support problem must see them all at
            # once, else it trades one for another without end.
            while rejoin and n_released > 0 and n_contacts < MAX_CONTACTS:
                n_released -= 1
                contacts[n_contacts] = released[n_released]
                n_contacts += 1
            for wall in range(N_WALLS):
                cid = _wall_id(wall)
                if (
                    rejoin
                    and n_contacts < MAX_CONTACTS
                    and abs(wall_gap(wall_normals, wall_offsets, wall, px, py, pz, r))
                    <= WALL_TOUCH * r
                    and not _member(cid, contacts, n_contacts)
                ):
                    contacts[n_contacts] = cid
                    n_contacts += 1
        rejoin = False
        for a in range(n_contacts):
            _contact_normal(
                contacts[a], px, py, pz, centers, wall_normals, wall_offsets, normals, a
            )
        forbidden = 0
        if n_blocked > 0:
            forbidden = _forbidden_mask(blocked, n_blocked, contacts, n_contacts)
        m, active[0], active[1], active[2], _, _, _, dx, dy, dz = solve_supports(
            normals, n_contacts, forbidden
        )
        if m < 0:
            counters[COUNT_DEGENERATE_SOLVES] += 1
            m = -1 - m
            # No admissible motion, within rounding above the floor or the equator of a sphere it
            # touches: a path that grazes a wall or a support where it reaches that level (a
            # double root, found only to about 1e-8 rad) stopped short of it, wedged in a slot
            # of exactly its width. Lowering the sphere to that level closes each contact by at
            # most the drop times its normal's upward part, far below the overlap tolerance;
            # from a support's equator it falls free, and on the floor it stops.
            # The shortfall scales with the radius of the arc, r plus the support's radius: a
            # fine rolling on a coarse sphere misses by up to 2e-7 of its own radius.
            level = r
            scale = r
            for a in range(n_contacts):
                cid = contacts[a]
                if cid >= 0:
                    scale = max(scale, r + radii[cid])
                    if centers[cid, 2] < pz and centers[cid, 2] > level:
                        level = centers[cid, 2]
            drop = pz - level
            closing = 0.0
            for a in range(n_contacts):
                closing = max(closing, drop * normals[a, 2])
            if 0.0 < drop <= FLOOR_SNAP * scale and closing <= FLOOR_SNAP_OVERLAP * r:
                # The drop is a motion like any other: a sphere it does not touch yet may lie
                # within it (one that fell from this same equator before, right below). Then it
                # stops on that sphere, which becomes a new contact, instead of entering it.
                z_hit, hit = _fall_event(
                    px,
                    py,
                    pz,
                    r,
                    level,
                    contacts,
                    n_contacts,
                    released,
                    n_released,
                    centers,
                    radii,
                    grid_sizes,
                    layout,
                    head,
                    next_in_cell,
                )
                counters[COUNT_LEVEL_SNAPS] += 1
                if hit >= 0 and n_contacts == MAX_CONTACTS:
                    state = FAILED  # as for an arc's contact: more than a sphere can have
                    continue
                if hit >= 0:
                    rejoin = pz - z_hit <= RELEASE_SKIP * r
                    if not rejoin:
                        n_released = 0
                        n_blocked = 0
                    pz = z_hit
                    contacts[n_contacts] = hit
                    n_contacts += 1
                    n_released = _remove(hit, released, n_released)
                    pending = hit
                    continue
                pz = level
                if level == r:
                    for a in range(min(n_contacts, 3)):
                        supports[a] = contacts[a]
                    state = ON_BOTTOM
                continue
            if n_blocked > 0:
                state = FAILED  # every admissible motion from here is blocked: give up
                continue
        if m == REST:
            for a in range(3):
                supports[a] = contacts[active[a]]
            state = RESTED
            continue
        # Contacts that carry no load are released here; the rest stay active.
        for a in range(n_contacts):
            if not _member(a, active, m):
                n_released = _add_released(contacts[a], released, n_released)
        for a in range(n_released):
            _contact_normal(
                released[a], px, py, pz, centers, wall_normals, wall_offsets, released_normals, a
            )
        for a in range(m):
            kept[a] = contacts[active[a]]
            for q in range(3):
                normals[a, q] = normals[active[a], q]
        for a in range(m):
            contacts[a] = kept[a]
        n_contacts = m

        if m == FREE_FALL:
            z_land, hit = _fall_event(
                px,
                py,
                pz,
                r,
                r,
                contacts,
                0,
                released,
                n_released,
                centers,
                radii,
                grid_sizes,
                layout,
                head,
                next_in_cell,
            )
            rejoin = pz - z_land <= RELEASE_SKIP * r
            if not rejoin:
                n_released = 0
                n_blocked = 0
            pz = z_land
            if hit < 0:
                state = ON_BOTTOM
                continue
            contacts[0] = hit
            n_contacts = 1
            n_released = _remove(hit, released, n_released)
            pending = hit
            continue

        # Build the arc: a great circle of the single support, or the groove circle of two.
        first = contacts[0]
        if m == 1:
            Q[0], Q[1], Q[2] = centers[first, 0], centers[first, 1], centers[first, 2]
        else:
            second = contacts[1]
            if first >= 0 and second >= 0:
                ox, oy, oz = centers[first, 0], centers[first, 1], centers[first, 2]
                ax = centers[second, 0] - ox
                ay = centers[second, 1] - oy
                az = centers[second, 2] - oz
            else:
                sphere = first if first >= 0 else second
                wall = second if first >= 0 else first
                ox, oy, oz = centers[sphere, 0], centers[sphere, 1], centers[sphere, 2]
                ax, ay, az = groove_axis(
                    wall_normals, wall_offsets, _wall_index(wall), ox, oy, oz, px, py, pz
                )
            an = math.sqrt(ax * ax + ay * ay + az * az)
            axis[0], axis[1], axis[2] = ax / an, ay / an, az / an
            t_axis = (px - ox) * axis[0] + (py - oy) * axis[1] + (pz - oz) * axis[2]
            Q[0] = ox + t_axis * axis[0]
            Q[1] = oy + t_axis * axis[1]
            Q[2] = oz + t_axis * axis[2]
        ux, uy, uz = px - Q[0], py - Q[1], pz - Q[2]
        rho = math.sqrt(ux * ux + uy * uy + uz * uz)
        u[0], u[1], u[2] = ux / rho, uy / rho, uz / rho
        dnorm = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dnorm <= DELTA_TOL:
            tx, ty, tz = 0.0, 0.0, 0.0
            for a in range(n_released):
                tx += released_normals[a, 0]
                ty += released_normals[a, 1]
                tz += released_normals[a, 2]
            v[0], v[1], v[2], decided = _tie_direction(
                m, u[0], u[1], u[2], axis[0], axis[1], axis[2], tx, ty, tz, 0.0
            )
            if not decided:
                counters[COUNT_RANDOM_TIES] += 1
                v[0], v[1], v[2], _ = _tie_direction(
                    m, u[0], u[1], u[2], axis[0], axis[1], axis[2], tx, ty, tz, rng.random()
                )
        elif m == 1:
            dot = dx * u[0] + dy * u[1] + dz * u[2]
            vx, vy, vz = dx - dot * u[0], dy - dot * u[1], dz - dot * u[2]
            vn = math.sqrt(vx * vx + vy * vy + vz * vz)
            v[0], v[1], v[2] = vx / vn, vy / vn, vz / vn
        else:
            wx = axis[1] * u[2] - axis[2] * u[1]
            wy = axis[2] * u[0] - axis[0] * u[2]
            wz = axis[0] * u[1] - axis[1] * u[0]
            wn = math.sqrt(wx * wx + wy * wy + wz * wz)
            if wx * dx + wy * dy + wz * dz < 0.0:
                wn = -wn
            v[0], v[1], v[2] = wx / wn, wy / wn, wz / wn

        # A wall the sphere touches while the arc runs along it within rounding (the support's
        # centre in the same wall plane) gets the arc exactly parallel to it.
        for wall in range(N_WALLS):
            u[0], u[1], u[2], v[0], v[1], v[2] = wall_parallel(
                wall_normals, wall_offsets, wall, px, py, pz, r, u[0], u[1], u[2], v[0], v[1], v[2]
            )
        if n_released > 0:
            blocker = _blocking_release(
                Q[0], Q[1], Q[2], rho, u[0], u[1], u[2], v[0], v[1], v[2], r, released,
                n_released, centers, radii, wall_normals, wall_offsets
            )
            if blocker != NO_SUPPORT:
                if n_blocked == MAX_BLOCKED or n_contacts == MAX_CONTACTS:
                    state = FAILED
                    continue
                # Keep it as a contact and solve again without this motion's subset.
                blocked[n_blocked, 0] = contacts[0]
                blocked[n_blocked, 1] = contacts[1] if m == 2 else NO_SUPPORT
                n_blocked += 1
                contacts[n_contacts] = blocker
                n_contacts += 1
                n_released = _remove(blocker, released, n_released)
                counters[COUNT_BLOCKED_ARCS] += 1
                continue

        # Events along the arc, earliest wins.
        best_s = lowest_point_angle(u[2], v[2])
        kind = _EVENT_LOWEST
        who = -1
        s = entering_root(Q[2] - r, rho * u[2], rho * v[2], best_s, 1e-12 * r, 0.0)
        if s < best_s:
            best_s, kind = s, _EVENT_BOTTOM
        # A support is released where its normal force falls to zero: on one support the force
        # is n_z, in a groove see _groove_release_coefficients.
        if m == 1:
            s = entering_root(0.0, u[2], v[2], best_s, 1e-13, 0.0)
            if s < best_s:
                best_s, kind, who = s, _EVENT_RELEASE, 0
        else:
            cos_gamma = (
                normals[0, 0] * normals[1, 0]
                + normals[0, 1] * normals[1, 1]
                + normals[0, 2] * normals[1, 2]
            )
            alpha0, beta0, alpha1, beta1 = 0.0, 0.0, 0.0, 0.0
            if contacts[0] >= 0:
                c0 = contacts[0]
                alpha0, beta0 = _normal_z_terms(
                    Q[2], rho, px, py, pz, centers[c0, 0], centers[c0, 1], centers[c0, 2]
                )
            if contacts[1] >= 0:
                c1 = contacts[1]
                alpha1, beta1 = _normal_z_terms(
                    Q[2], rho, px, py, pz, centers[c1, 0], centers[c1, 1], centers[c1, 2]
                )
            D, A, B = _groove_release_coefficients(
                cos_gamma, u[2], v[2], alpha0, beta0, alpha1, beta1
            )
            s = entering_root(D, A, B, best_s, 1e-13, 0.0)
            if s < best_s:
                best_s, kind, who = s, _EVENT_RELEASE, 0
            D, A, B = _groove_release_coefficients(
                cos_gamma, u[2], v[2], alpha1, beta1, alpha0, beta0
            )
            s = entering_root(D, A, B, best_s, 1e-13, 0.0)
            if s < best_s:
                best_s, kind, who = s, _EVENT_RELEASE, 1
        for wall in range(N_WALLS):
            cid = _wall_id(wall)
            if _member(cid, contacts, n_contacts):
                continue
            skip = RELEASE_SKIP if _member(cid, released, n_released) else 0.0
            s = wall_arc_root(
                wall_normals, wall_offsets, wall, Q[0], Q[1], Q[2], rho, u[0], u[1], u[2], v[0],
                v[1], v[2], r, best_s, 1e-12 * r, skip
            )
            if s < best_s:
                best_s, kind, who = s, _EVENT_CONTACT, cid
        s, hit = _arc_sphere_event(
            Q[0],
            Q[1],
            Q[2],
            rho,
            u[0],
            u[1],
            u[2],
            v[0],
            v[1],
            v[2],
            r,
            best_s,
            contacts[0],
            contacts[1] if n_contacts == 2 else NO_SUPPORT,
            released,
            n_released,
            centers,
            radii,
            grid_sizes,
            layout,
            head,
            next_in_cell,
        )
        if hit >= 0 and s <= best_s:
            best_s, kind, who = s, _EVENT_CONTACT, hit

        cs, sn = math.cos(best_s), math.sin(best_s)
        px = Q[0] + rho * (cs * u[0] + sn * v[0])
        py = Q[1] + rho * (cs * u[1] + sn * v[1])
        pz = Q[2] + rho * (cs * u[2] + sn * v[2])
        if kind == _EVENT_BOTTOM:
            pz = r
            for a in range(n_contacts):
                supports[a] = contacts[a]
            state = ON_BOTTOM
            continue
        if best_s > RELEASE_SKIP:
            n_released = 0
            n_blocked = 0
        if kind == _EVENT_CONTACT and n_contacts == MAX_CONTACTS:
            state = FAILED  # more simultaneous contacts than a sphere can have but in a lattice
        elif kind == _EVENT_CONTACT:
            contacts[n_contacts] = who
            n_contacts += 1
            n_released = _remove(who, released, n_released)
            pending = who
            rejoin = best_s <= RELEASE_SKIP
        elif kind == _EVENT_RELEASE:
            n_released = _add_released(contacts[who], released, n_released)
            if who == 0 and m == 2:
                contacts[0] = contacts[1]
            n_contacts = m - 1
    if state == _MOVING:
        state = FAILED  # event budget exhausted
    counters[COUNT_FAILED_SPHERE] += state == FAILED  # unconditional use: see the loop's note
    final[0], final[1], final[2] = px, py, pz
    return state
