"""The quasi-static motion model: one sphere moved exactly from event to event to its rest.

(packbed.kernels.filling draws the spheres and calls settle_sphere for each.)

A sphere enters above the bed at a random (x, y) and falls. At every new contact the adhesion test
is made; if it does not stick, the support problem (packbed.kernels.geometry.solve_supports) says
which contacts carry it and it moves on quasi-statically: free fall, rolling on one support (an arc
of a great circle in the vertical plane), or rolling in the groove of two (an arc about the axis
through them). The next event along each path (a new contact, a support whose normal force falls
to zero, the floor) is the first root of a sinusoid, so no overlap is ever made and then corrected.
It stops on the floor, when it sticks, or in a stable position on three supports.

The event loop is here; its pieces are by job in packbed.kernels.search (the grid search for the
first contact along a fall or an arc), arcs (the sinusoids' coefficients along an arc), ties (the
tie-breaking and re-entry decisions) and contact_lists (the lists of contact ids).
"""

import math

import numpy as np

from packbed.kernels import cylinder
from packbed.kernels.adhesion import adhesion_coefficient, sticks
from packbed.kernels.arcs import groove_release_coefficients, normal_z_terms
from packbed.kernels.contact_lists import add_released, member, remove
from packbed.kernels.container import (
    CURVED_ROW,
    N_WALLS,
    NO_SUPPORT,
    WALL_CYLINDER,
    curved_arc_root,
    plane_arc_root,
    row_gap,
    row_kind,
    row_normal,
    row_parallel,
)
from packbed.kernels.container import wall_id as _wall_id
from packbed.kernels.container import wall_index as _wall_index
from packbed.kernels.geometry import (
    DELTA_TOL,
    FREE_FALL,
    MAX_CONTACTS,
    REST,
    entering_root,
    lowest_point_angle,
    solve_rows,
    solve_supports,
)
from packbed.kernels.groove import GROOVE_CONTACT, GROOVE_FLOOR, GROOVE_SAFE_POINT, groove_step
from packbed.kernels.jit import inlined, kernel
from packbed.kernels.search import RELEASE_SKIP, arc_sphere_event, fall_event
from packbed.kernels.ties import (
    blocking_release,
    forbidden_mask,
    leaving_direction,
    tie_direction,
)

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
COUNT_REST_GAPS_CLOSED = 6
COUNT_GROOVE_GAPS_CLOSED = 7
N_COUNTERS = 8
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
# A rest whose three supports are not all within GAP_ROUNDING of its radius (a support rejoined
# where it was left, up to RELEASE_SKIP (r + R) away) is moved onto all three, when that moves it
# by at most REST_SHIFT_MAX of its radius; so is a sphere meeting a sphere in the groove of the
# tube wall and another, by at most GROOVE_SHIFT_MAX (see close_gaps).
GAP_ROUNDING = 1e-12
REST_SHIFT_MAX = 1e-7
GROOVE_SHIFT_MAX = 1e-6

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
        w = _wall_index(cid)
        out[row, 0], out[row, 1], out[row, 2] = row_normal(
            wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2], wall_offsets[w], px, py,
            pz
        )


@kernel
def _contact_gap(cid, px, py, pz, r, centers, radii, wall_normals, wall_offsets, out, row):
    """Gap between the moving sphere at p and contact cid (negative: overlap), into out[row]
    (an index, not a view: see _contact_normal)."""
    if cid >= 0:
        dx = px - centers[cid, 0]
        dy = py - centers[cid, 1]
        dz = pz - centers[cid, 2]
        out[row] = math.sqrt(dx * dx + dy * dy + dz * dz) - r - radii[cid]
    else:
        w = _wall_index(cid)
        out[row] = row_gap(wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2],
                           wall_offsets[w], px, py, pz, r)


@inlined
def close_gaps(px, py, pz, r, n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z, g0, g1, g2,
               max_shift):
    """(px, py, pz, closed): p moved to touch three contacts exactly, given their unit normals
    n_k (contact towards p) and gaps g_k there.

    Two places leave a contact a little short: a support rejoined at the point where it was left
    (settle_sphere's rejoin: a new contact met within RELEASE_SKIP of an arc from there) may be
    up to RELEASE_SKIP (r + R) away at a rest, over check()'s tolerance for a fine on a coarse
    sphere; and in the groove of the tube wall and a sphere, where the path turns vertical, one
    float step of its azimuth moves it far enough that a sphere it meets is up to 1e-6 r away
    (a finest sphere of the paper's four fractions in a tube 5 d wide: 3.6e-7 r, and that gap
    stayed to its rest). One Newton step on the three gaps (each gradient the contact's normal,
    n_k . dp = -g_k) closes them to rounding; it is taken only when a gap is above GAP_ROUNDING r
    (else p is unchanged, to the bit) and moves p by at most max_shift r (else p is kept as
    found, for check() to report). Scalars in: see solve_supports.
    """
    ok, dx, dy, dz = solve_rows(n0x, n0y, n0z, n1x, n1y, n1z, n2x, n2y, n2z, -g0, -g1, -g2)
    closed = (
        max(abs(g0), abs(g1), abs(g2)) > GAP_ROUNDING * r
        and ok
        and math.sqrt(dx * dx + dy * dy + dz * dz) <= max_shift * r
    )
    if closed:
        px, py, pz = px + dx, py + dy, pz + dz
    return px, py, pz, closed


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
                    and abs(row_gap(wall_normals[wall, 0], wall_normals[wall, 1],
                                    wall_normals[wall, 2], wall_offsets[wall], px, py, pz, r))
                    <= WALL_TOUCH * r
                    and not member(cid, contacts, n_contacts)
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
            forbidden = forbidden_mask(blocked, n_blocked, contacts, n_contacts)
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
                z_hit, hit = fall_event(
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
                    n_released = remove(hit, released, n_released)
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
            # The supports' normals into normals[:3] and their gaps into Q (free at a rest).
            for a in range(3):
                cid = contacts[active[a]]
                supports[a] = cid
                _contact_normal(cid, px, py, pz, centers, wall_normals, wall_offsets, normals, a)
                _contact_gap(cid, px, py, pz, r, centers, radii, wall_normals, wall_offsets, Q, a)
            px, py, pz, closed = close_gaps(
                px, py, pz, r, normals[0, 0], normals[0, 1], normals[0, 2], normals[1, 0],
                normals[1, 1], normals[1, 2], normals[2, 0], normals[2, 1], normals[2, 2], Q[0],
                Q[1], Q[2], REST_SHIFT_MAX
            )
            counters[COUNT_REST_GAPS_CLOSED] += closed
            state = RESTED
            continue
        # Contacts that carry no load are released here; the rest stay active.
        for a in range(n_contacts):
            if not member(a, active, m):
                n_released = add_released(contacts[a], released, n_released)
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

        # In the groove of a curved wall and one sphere the centre leaves the circles below: the
        # groove path of packbed.kernels.groove (docs/model.md, "Containers").
        tube_wall = -1
        if m == 2 and row_kind(
            wall_normals[CURVED_ROW, 2], wall_offsets[CURVED_ROW]
        ) == WALL_CYLINDER:
            for a in range(2):
                if contacts[a] == _wall_id(CURVED_ROW):
                    tube_wall = a
        if tube_wall >= 0:
            wall = contacts[tube_wall]
            sphere = contacts[1 - tube_wall]
            w = _wall_index(wall)
            tax, tay = wall_normals[w, 0], wall_normals[w, 1]
            rw = wall_normals[w, 2] - r
            cx, cy, cz = centers[sphere, 0], centers[sphere, 1], centers[sphere, 2]
            rs = r + radii[sphere]
            phi0 = math.atan2(py - tay, px - tax)
            sense = cylinder.groove_downhill(tax, tay, rw, cx, cy, cz, rs, 1.0, phi0)
            rests, _, _ = cylinder.groove_rest(tax, tay, rw, cx, cy, cz, rs, phi0)
            if sense == 0 and rests:
                supports[0], supports[1] = sphere, wall
                state = RESTED
                continue
            # At the top of the groove curve gravity chooses no sense: away from the contacts
            # just released (the sum of their normals along the curve's tangent), else at random.
            tie = 0.0
            for a in range(n_released):
                tie += released_normals[a, 1] * math.cos(phi0) - released_normals[a, 0] * math.sin(
                    phi0
                )
            tie_sense = 1.0 if tie > 0.0 else -1.0
            if sense == 0 and abs(tie) <= 1e-9:
                counters[COUNT_RANDOM_TIES] += 1
                tie_sense = 1.0 if rng.random() < 0.5 else -1.0
            phi_end, end_kind = cylinder.groove_end(
                tax, tay, rw, cx, cy, cz, rs, 1.0, phi0, tie_sense
            )
            phi, kind, who = groove_step(
                tax, tay, rw, r, sphere, phi0, phi_end, end_kind, RELEASE_SKIP, released,
                n_released, centers, radii, grid_sizes, layout, head, next_in_cell
            )
            px, py, pz, _ = cylinder.groove_point(tax, tay, rw, cx, cy, cz, rs, 1.0, phi)
            moved = abs(phi - phi0) > RELEASE_SKIP
            if moved:
                n_released = 0
                n_blocked = 0
            if kind == GROOVE_FLOOR:
                pz = r
                supports[0], supports[1] = sphere, wall
                state = ON_BOTTOM
            elif kind == GROOVE_CONTACT and n_contacts == MAX_CONTACTS:
                state = FAILED
            elif kind == GROOVE_CONTACT:
                # Onto the wall, the support and the sphere met exactly (close_gaps); normals[:3]
                # and Q are free here (the next event computes them again).
                for a in range(3):
                    cid = wall if a == 0 else (sphere if a == 1 else who)
                    _contact_normal(cid, px, py, pz, centers, wall_normals, wall_offsets,
                                    normals, a)
                    _contact_gap(cid, px, py, pz, r, centers, radii, wall_normals, wall_offsets,
                                 Q, a)
                px, py, pz, closed = close_gaps(
                    px, py, pz, r, normals[0, 0], normals[0, 1], normals[0, 2], normals[1, 0],
                    normals[1, 1], normals[1, 2], normals[2, 0], normals[2, 1], normals[2, 2],
                    Q[0], Q[1], Q[2], GROOVE_SHIFT_MAX
                )
                counters[COUNT_GROOVE_GAPS_CLOSED] += closed
                contacts[n_contacts] = who
                n_contacts += 1
                n_released = remove(who, released, n_released)
                pending = who
                rejoin = not moved
            elif kind == cylinder.GROOVE_SUPPORT_RELEASE:
                n_released = add_released(sphere, released, n_released)
                contacts[0] = wall
                n_contacts = 1
            elif kind == cylinder.GROOVE_WALL_RELEASE:
                n_released = add_released(wall, released, n_released)
                contacts[0] = sphere
                n_contacts = 1
            elif kind != GROOVE_SAFE_POINT and not moved:
                # At the lowest point already, but not held there (a force at FORCE_TOL): give up
                # rather than loop.
                state = FAILED
            continue

        if m == FREE_FALL:
            z_land, hit = fall_event(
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
            n_released = remove(hit, released, n_released)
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
                # A plane's groove circle is about its normal (the groove of a cylinder is
                # the groove path above).
                w = _wall_index(wall)
                ax, ay, az = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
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
            v[0], v[1], v[2], decided = tie_direction(
                m, u[0], u[1], u[2], axis[0], axis[1], axis[2], tx, ty, tz, 0.0
            )
            if not decided:
                counters[COUNT_RANDOM_TIES] += 1
                v[0], v[1], v[2], _ = tie_direction(
                    m, u[0], u[1], u[2], axis[0], axis[1], axis[2], tx, ty, tz, rng.random()
                )
            # The sum of their normals (or the random way) may still run into one of them.
            v[0], v[1], v[2] = leaving_direction(
                m, u[0], u[1], u[2], v[0], v[1], v[2], released_normals, n_released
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
            u[0], u[1], u[2], v[0], v[1], v[2] = row_parallel(
                wall_normals[wall, 0], wall_normals[wall, 1], wall_normals[wall, 2],
                wall_offsets[wall], px, py, pz, r, u[0], u[1], u[2], v[0], v[1], v[2]
            )
        if n_released > 0:
            blocker = blocking_release(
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
                n_released = remove(blocker, released, n_released)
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
        # is n_z, in a groove see groove_release_coefficients.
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
                alpha0, beta0 = normal_z_terms(
                    Q[2], rho, px, py, pz, centers[c0, 0], centers[c0, 1], centers[c0, 2]
                )
            if contacts[1] >= 0:
                c1 = contacts[1]
                alpha1, beta1 = normal_z_terms(
                    Q[2], rho, px, py, pz, centers[c1, 0], centers[c1, 1], centers[c1, 2]
                )
            D, A, B = groove_release_coefficients(
                cos_gamma, u[2], v[2], alpha0, beta0, alpha1, beta1
            )
            s = entering_root(D, A, B, best_s, 1e-13, 0.0)
            if s < best_s:
                best_s, kind, who = s, _EVENT_RELEASE, 0
            D, A, B = groove_release_coefficients(
                cos_gamma, u[2], v[2], alpha1, beta1, alpha0, beta0
            )
            s = entering_root(D, A, B, best_s, 1e-13, 0.0)
            if s < best_s:
                best_s, kind, who = s, _EVENT_RELEASE, 1
        for wall in range(N_WALLS):
            cid = _wall_id(wall)
            if member(cid, contacts, n_contacts):
                continue
            skip = RELEASE_SKIP if member(cid, released, n_released) else 0.0
            s = plane_arc_root(
                wall_normals[wall, 0], wall_normals[wall, 1], wall_normals[wall, 2],
                wall_offsets[wall], Q[0], Q[1], Q[2], rho, u[0], u[1], u[2], v[0], v[1], v[2], r,
                best_s, 1e-12 * r, skip
            )
            if s < best_s:
                best_s, kind, who = s, _EVENT_CONTACT, cid
        # The curved wall (a tube's), once: its root is a quartic's (inf for a box).
        cid = _wall_id(CURVED_ROW)
        if not member(cid, contacts, n_contacts):
            skip = RELEASE_SKIP if member(cid, released, n_released) else 0.0
            s = curved_arc_root(
                wall_normals[CURVED_ROW, 0], wall_normals[CURVED_ROW, 1],
                wall_normals[CURVED_ROW, 2], wall_offsets[CURVED_ROW], Q[0], Q[1], rho, u[0],
                u[1], v[0], v[1], r, best_s, 1e-12 * r, skip
            )
            if s < best_s:
                best_s, kind, who = s, _EVENT_CONTACT, cid
        s, hit = arc_sphere_event(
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
            n_released = remove(who, released, n_released)
            pending = who
            rejoin = best_s <= RELEASE_SKIP
        elif kind == _EVENT_RELEASE:
            n_released = add_released(contacts[who], released, n_released)
            if who == 0 and m == 2:
                contacts[0] = contacts[1]
            n_contacts = m - 1
    if state == _MOVING:
        state = FAILED  # event budget exhausted
    counters[COUNT_FAILED_SPHERE] += state == FAILED  # unconditional use: see the loop's note
    final[0], final[1], final[2] = px, py, pz
    return state
