"""The inertial settle step: one sphere from release to rest under eqs. (4)-(5), event by event.

A first working version of the event loop of docs/inertial.md, with the same arguments as
deposition.settle_sphere (the model's parameters travel in the workspace), ready for the
motion-model seam. At each event point the contacts are found from the geometry; a new support
gets the adhesion test of eq. (3); the velocity is projected onto the cone of admissible
velocities (impact.project_velocity); the rest rule is tried; the carrying supports follow from
the dynamic support problem (carrying_supports); and the sphere flies (flight.py), slides on a
circle (sliding.py's closed forms) or slides on one support with a sideways velocity
(sliding.slide_on_sphere) to the next event. It stops on the floor, when it sticks, or at rest.
Not yet tuned for speed: unlike settle_sphere it has several ways out and leaves numba's
reference counts in place.
"""

import math

import numpy as np

from packbed.kernels.adhesion import adhesion_coefficient, sticks
from packbed.kernels.contact_lists import member as _member
from packbed.kernels.container import (
    N_WALLS,
    NO_SUPPORT,
    wall_arc_coefficients,
    wall_gap,
    wall_parallel,
)
from packbed.kernels.container import wall_id as _wall_id
from packbed.kernels.container import wall_index as _wall_index
from packbed.kernels.deposition import (
    _MOVING,
    COUNT_EVENTS,
    COUNT_FAILED_SPHERE,
    COUNT_RANDOM_TIES,
    FAILED,
    ON_BOTTOM,
    RESTED,
    STUCK,
)
from packbed.kernels.flight import flight_state, plane_touch_time, sphere_touch_time
from packbed.kernels.geometry import MAX_CONTACTS, REST, TWO_PI, entering_root, solve_supports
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
from packbed.kernels.impact import project_velocity
from packbed.kernels.jit import kernel
from packbed.kernels.search import RELEASE_SKIP
from packbed.kernels.search import arc_sphere_event as _arc_sphere_event
from packbed.kernels.sliding import (
    EVENT_FAILED,
    EVENT_LIFT_OFF,
    EVENT_NONE,
    EVENT_TURN,
    SLIDE_TOL,
    circle_first_event,
    circle_state,
    groove_normal_terms,
    groove_reaction_coefficients,
    single_reaction_coefficients,
    slide_on_sphere,
    speed2_coefficients,
)
from packbed.kernels.ties import tie_direction as _tie_direction

# The model's parameters, in the workspace's `motion` array.
# Drag-free: the flight and slide kernels take drag, the circles do not yet (docs/inertial.md).
MOTION_G, MOTION_REST_ENERGY, MOTION_RELEASE_MODE, MOTION_RELEASE_HEIGHT = 0, 1, 2, 3
MOTION_VX, MOTION_VY, MOTION_VZ = 4, 5, 6
MOTION_COLLAPSE_RATE = 7
N_MOTION = 8
# Release modes: `height` above the start point deposit() gives (just above the local bed), or
# at the top of the container (the paper's choice: z = box height - r, or the start if higher).
RELEASE_ABOVE_BED = 0
RELEASE_AT_TOP = 1
# The rest rule: kinetic energy below this fraction of m g r in a statically stable set of
# contacts ends the motion (inelastic collapse in a pocket). Chosen, not measured (see docs).
REST_ENERGY = 1e-6
# The collapse rule: a contact left after an impact at a rate below this times sqrt(g r) is kept
# (see settle_sphere_inertial). Chosen, not measured.
COLLAPSE_RATE = 1e-3

# Counters of the inertial model (indices into the workspace's counter array).
COUNT_IMPACTS = 0  # impacts that changed the velocity
COUNT_LIFT_OFFS = 1
COUNT_TURNS = 2  # turning points on a circle
COUNT_REST_RULE = 3  # rests reached with kinetic energy left (the rest rule fired)
COUNT_PENDULUM = 4  # slides integrated (sideways velocity on one support)
COUNT_COLLAPSE = 5  # contacts kept by the collapse rule
COUNT_HELD = 6  # rests held by adhesion pulls on three contacts (recorded as stuck)
N_INERTIAL_COUNTERS = 7
# Where the parameters and the counters are in the workspace (make_inertial_workspace).
WORKSPACE_MOTION = 8
WORKSPACE_COUNTERS = 9

# A sphere or wall within TOUCH_TOL of the smaller radius touches it at an event point.
TOUCH_TOL = 1e-9
# Support-problem tolerances: forces and normal accelerations in units of g; a velocity within
# PLANAR_TOL of the vertical plane through the normal is put into it (a closed-form circle).
CARRY_TOL = 1e-10
# A contact whose gap grows faster than SEPARATION_TOL (|v| + sqrt(g r)) leaves at first order.
SEPARATION_TOL = 1e-10
PLANAR_TOL = 1e-9
# A circle along a wall is snapped parallel to it if that moves its start by at most this
# fraction of r (a tenth of the contact tolerance).
WALL_SNAP_U_INERTIAL = 1e-10
# A speed below REST_SPEED sqrt(g r) after an impact is no motion: the sphere is at rest, and
# the support problem (not the sign of a rate of that size) says where it goes. Such speeds are
# what event-long slides leave near rest: on a slide of 1e-8 s into a contact the support
# problem had let go at a rate of 1e-11 (first order) while it closed at second, then an
# impact, again and again (Fig. 4 K = 0.3 replica 0, spheres 42,034 and 67,784). At this speed
# the sphere would move 1e-8 r in a time sqrt(r / g).
REST_SPEED = 1e-8
# Obstacles gathered for one integrated slide (spheres within reach of its path).
OBSTACLE_CAPACITY = 4096
# An integrated slide's centre travels at most SLIDE_TRAVEL r before a new event (its horizon),
# less when more than OBSTACLE_CAPACITY spheres lie within reach of that path.
SLIDE_TRAVEL = 2.0



def make_inertial_workspace(g=9.81, rest_energy=REST_ENERGY, release_mode=0,
                            release_height=0.0, velocity=(0.0, 0.0, 0.0),
                            collapse_rate=COLLAPSE_RATE):
    """Scratch arrays and parameters of settle_sphere_inertial (allocated once per run)."""
    motion = np.array(
        [g, rest_energy, release_mode, release_height, *velocity, collapse_rate],
        dtype=np.float64,
    )
    return (
        np.empty(MAX_CONTACTS, dtype=np.int64),  # contacts at the current point
        np.empty(MAX_CONTACTS, dtype=np.int64),  # contacts at the previous point
        np.empty((MAX_CONTACTS, 3)),  # their normals
        np.empty(MAX_CONTACTS),  # curvature terms |v|^2 / rho_k
        np.empty(MAX_CONTACTS),  # adhesion pulls K_k g
        np.empty((OBSTACLE_CAPACITY, 3)),  # obstacles of an integrated slide
        np.empty(OBSTACLE_CAPACITY),
        np.zeros(OBSTACLE_CAPACITY + N_WALLS, dtype=np.bool_),
        motion,
        np.zeros(N_INERTIAL_COUNTERS, dtype=np.int64),
    )


@kernel
def carrying_supports(n, count, curv, pull, g, excluded, separating):
    """Which contacts carry a sphere moving tangentially to them, and its acceleration.

    A contact either carries (active: push N_k >= 0 and its adhesion pull pull_k, so the net
    contact force f_k = N_k - pull_k >= -pull_k, and the gap's normal acceleration
    w_k = curv_k + n_k . a = 0) or is leaving (no push, no pull, w_k >= 0), with curv_k =
    |v|^2 / rho_k for a sphere, 0 for a plane and a = -g e_z + sum_active f_k n_k. A contact
    that is not carrying exerts no pull: its push is zero, so it lifts off (an earlier form
    that kept every pull let the pulls of leaving spheres press the sphere into a side wall,
    which then "carried" it alone, and the motion was computed about no sphere at all). Side
    walls carry no weight (horizontal normals: f_k = 0). Returns (m, i0, i1,
    i2, ax, ay, az): m = 0 (flight), 1, 2 or 3 carrying contacts (indices i0, i1, i2; three
    hold it with a = 0), or -1 if no subset passes (degenerate input). Contacts in the bit masks
    excluded (just lifted off) and separating (leaving at first order, n_k . v > 0) take no
    part.
    """
    tol = CARRY_TOL * g
    skip = separating | excluded
    ok = True
    for k in range(count):
        if not skip & (1 << k):
            ok = ok and curv[k] - g * n[k, 2] >= -tol
    if ok:
        return 0, -1, -1, -1, 0.0, 0.0, -g
    for i in range(count):
        if skip & (1 << i):
            continue
        fi = -(curv[i] - g * n[i, 2])
        if fi + pull[i] <= tol:
            continue
        ax, ay, az = fi * n[i, 0], fi * n[i, 1], -g + fi * n[i, 2]
        ok = True
        for k in range(count):
            if k != i and not skip & (1 << k):
                ok = ok and curv[k] + n[k, 0] * ax + n[k, 1] * ay + n[k, 2] * az >= -tol
        if ok:
            return 1, i, -1, -1, ax, ay, az
    for i in range(count):
        for j in range(i + 1, count):
            if skip & ((1 << i) | (1 << j)):
                continue
            c = n[i, 0] * n[j, 0] + n[i, 1] * n[j, 1] + n[i, 2] * n[j, 2]
            det = 1.0 - c * c
            if det < 1e-14:
                continue
            bi = -(curv[i] - g * n[i, 2])
            bj = -(curv[j] - g * n[j, 2])
            fi = (bi - c * bj) / det
            fj = (bj - c * bi) / det
            if fi + pull[i] <= tol or fj + pull[j] <= tol:
                continue
            ax = fi * n[i, 0] + fj * n[j, 0]
            ay = fi * n[i, 1] + fj * n[j, 1]
            az = -g + fi * n[i, 2] + fj * n[j, 2]
            ok = True
            for k in range(count):
                if k != i and k != j and not skip & (1 << k):
                    ok = ok and curv[k] + n[k, 0] * ax + n[k, 1] * ay + n[k, 2] * az >= -tol
            if ok:
                return 2, i, j, -1, ax, ay, az
    # Three contacts holding it at rest (a = 0), which may need their pulls (held by adhesion
    # on contacts that could not hold it by their pushes alone): sum f_k n_k = g e_z.
    for i in range(count):
        for j in range(i + 1, count):
            for k in range(j + 1, count):
                if skip & ((1 << i) | (1 << j) | (1 << k)):
                    continue
                # Cramer's rule with the columns n_i, n_j, n_k and the right-hand side g e_z.
                cx = n[j, 1] * n[k, 2] - n[j, 2] * n[k, 1]
                cy = n[j, 2] * n[k, 0] - n[j, 0] * n[k, 2]
                cz = n[j, 0] * n[k, 1] - n[j, 1] * n[k, 0]
                det = n[i, 0] * cx + n[i, 1] * cy + n[i, 2] * cz
                if abs(det) < 1e-12:
                    continue
                fi = g * cz / det
                fj = g * (n[k, 0] * n[i, 1] - n[k, 1] * n[i, 0]) / det
                fk = g * (n[i, 0] * n[j, 1] - n[i, 1] * n[j, 0]) / det
                if fi + pull[i] >= -tol and fj + pull[j] >= -tol and fk + pull[k] >= -tol:
                    ok = True
                    for q in range(count):
                        if q != i and q != j and q != k and not skip & (1 << q):
                            ok = ok and curv[q] >= -tol
                    if ok:
                        return 3, i, j, k, 0.0, 0.0, 0.0
    return -1, -1, -1, -1, 0.0, 0.0, -g


@kernel
def _touching(px, py, pz, r, centers, radii, grid_sizes, layout, head, next_in_cell,
              wall_normals, wall_offsets, contacts):
    """Contacts of a sphere at p (gap within TOUCH_TOL of the smaller radius, as check() takes
    it; a wall: of r) into contacts; returns their number, or -1 when there are more than
    MAX_CONTACTS."""
    count = 0
    tol = TOUCH_TOL * r
    for c in range(grid_sizes.shape[0]):
        h = grid_sizes[c, CELL_SIZE]
        reach = r + grid_sizes[c, CLASS_RMAX] + tol
        nx, ny, nz = layout[c, NX], layout[c, NY], layout[c, NZ]
        iz_top = min(cell_index(pz + reach, h, nz), layout[c, NZ_ALLOC] - 1)  # allocated layers
        for iz in range(cell_index(pz - reach, h, nz), iz_top + 1):
            for ix in range(cell_index(px - reach, h, nx), cell_index(px + reach, h, nx) + 1):
                base = layout[c, HEAD_START] + (iz * nx + ix) * ny
                for iy in range(cell_index(py - reach, h, ny), cell_index(py + reach, h, ny) + 1):
                    j = head[base + iy]
                    while j >= 0:
                        dx, dy, dz = px - centers[j, 0], py - centers[j, 1], pz - centers[j, 2]
                        gap = math.sqrt(dx * dx + dy * dy + dz * dz) - r - radii[j]
                        if gap <= TOUCH_TOL * min(r, radii[j]):  # as check() measures it
                            if count == MAX_CONTACTS:
                                return -1
                            contacts[count] = j
                            count += 1
                        j = next_in_cell[j]
    for w in range(N_WALLS):
        if wall_gap(wall_normals, wall_offsets, w, px, py, pz, r) <= tol:
            if count == MAX_CONTACTS:
                return -1
            contacts[count] = _wall_id(w)
            count += 1
    return count


@kernel
def _flight_sphere_event(px, py, pz, vx, vy, vz, g, r, t_limit, centers, radii, grid_sizes,
                         layout, head, next_in_cell, contacts, n_c):
    """First sphere touched along the parabola from (p, v) before t_limit: (t, sphere) or
    (t_limit, -1). The flight is searched in time pieces of about four radii of travel, each
    visiting the cells of every size class within reach of the piece's bounding box. The n_c
    contacts at p are released (the support problem let them go: their root at t = 0 is not
    judged again, flight.sphere_touch_time)."""
    best_t, best = t_limit, -1
    t0 = 0.0
    while t0 < best_t:
        speed = math.sqrt(vx * vx + vy * vy + (vz - g * t0) ** 2)
        t1 = min(best_t, t0 + 4.0 * r / max(speed, math.sqrt(g * r)))
        x0, y0, z0, _, _, _ = flight_state(px, py, pz, vx, vy, vz, g, t0)
        x1, y1, z1, _, _, _ = flight_state(px, py, pz, vx, vy, vz, g, t1)
        z_lo, z_hi = min(z0, z1), max(z0, z1)
        t_apex = vz / g
        if t0 < t_apex < t1:
            z_hi = pz + 0.5 * vz * vz / g
        for c in range(grid_sizes.shape[0]):
            h = grid_sizes[c, CELL_SIZE]
            reach = r + grid_sizes[c, CLASS_RMAX]
            nx, ny, nz = layout[c, NX], layout[c, NY], layout[c, NZ]
            iz_top = min(cell_index(z_hi + reach, h, nz), layout[c, NZ_ALLOC] - 1)
            for iz in range(cell_index(z_lo - reach, h, nz), iz_top + 1):
                for ix in range(cell_index(min(x0, x1) - reach, h, nx),
                                cell_index(max(x0, x1) + reach, h, nx) + 1):
                    base = layout[c, HEAD_START] + (iz * nx + ix) * ny
                    for iy in range(cell_index(min(y0, y1) - reach, h, ny),
                                    cell_index(max(y0, y1) + reach, h, ny) + 1):
                        j = head[base + iy]
                        while j >= 0:
                            t = sphere_touch_time(px, py, pz, vx, vy, vz, g, centers[j, 0],
                                                  centers[j, 1], centers[j, 2], r + radii[j],
                                                  best_t, _member(j, contacts, n_c))
                            if t < best_t:
                                best_t, best = t, j
                            j = next_in_cell[j]
        t0 = t1
    return best_t, best


@kernel
def _gather_obstacles(cx, cy, cz, rho, px, py, pz, travel, support, r, centers, radii,
                      grid_sizes, layout, head, next_in_cell, obst_centers, obst_rr):
    """Spheres other than the support that a sphere sliding on it from p can touch while its
    centre stays within travel of p (and, on the support, within rho of c): centres within
    travel + r + r_j of p and rho + r + r_j of c, into the obstacle arrays; returns their number
    (-1: too many)."""
    count = 0
    for c in range(grid_sizes.shape[0]):
        h = grid_sizes[c, CELL_SIZE]
        reach = travel + r + grid_sizes[c, CLASS_RMAX]
        nx, ny, nz = layout[c, NX], layout[c, NY], layout[c, NZ]
        iz_top = min(cell_index(pz + reach, h, nz), layout[c, NZ_ALLOC] - 1)  # allocated layers
        for iz in range(cell_index(pz - reach, h, nz), iz_top + 1):
            for ix in range(cell_index(px - reach, h, nx), cell_index(px + reach, h, nx) + 1):
                base = layout[c, HEAD_START] + (iz * nx + ix) * ny
                for iy in range(cell_index(py - reach, h, ny), cell_index(py + reach, h, ny) + 1):
                    j = head[base + iy]
                    while j >= 0:
                        dx, dy, dz = px - centers[j, 0], py - centers[j, 1], pz - centers[j, 2]
                        near = math.sqrt(dx * dx + dy * dy + dz * dz) <= travel + r + radii[j]
                        dx, dy, dz = cx - centers[j, 0], cy - centers[j, 1], cz - centers[j, 2]
                        near = near and (
                            math.sqrt(dx * dx + dy * dy + dz * dz) <= rho + r + radii[j])
                        if j != support and near:
                            if count == obst_rr.size:
                                return -1
                            obst_centers[count, 0] = centers[j, 0]
                            obst_centers[count, 1] = centers[j, 1]
                            obst_centers[count, 2] = centers[j, 2]
                            obst_rr[count] = r + radii[j]
                            count += 1
                        j = next_in_cell[j]
    return count


@kernel
def settle_sphere_inertial(rng, r, px, py, pz, centers, radii, adhesion, box, wall_normals,
                           wall_offsets, grid_sizes, layout, head, next_in_cell, final, supports,
                           counters, workspace, max_events):
    """Move one sphere of radius r released at (px, py, pz) to its final place, with inertia.

    The arguments and results of deposition.settle_sphere (final centre, supports, status
    ON_BOTTOM / STUCK / RESTED / FAILED); the model's parameters and counters are in workspace
    (make_inertial_workspace).
    """
    (contacts, old, normals, curv, pull, obst_centers, obst_rr, touching, motion,
     icounters) = workspace
    g = motion[MOTION_G]
    rest_energy = motion[MOTION_REST_ENERGY]
    collapse_rate = motion[MOTION_COLLAPSE_RATE]
    if motion[MOTION_RELEASE_MODE] == RELEASE_AT_TOP:
        pz = max(pz, box[2] - r)
    else:
        pz += motion[MOTION_RELEASE_HEIGHT]
    vx, vy, vz = motion[MOTION_VX], motion[MOTION_VY], motion[MOTION_VZ]
    for k in range(3):
        supports[k] = NO_SUPPORT
    n_c = 0
    lifted = NO_SUPPORT - 100  # a contact id that just lifted off (none: an impossible id)
    state = _MOVING
    n_events = 0
    while state == _MOVING and n_events < max_events:
        n_events += 1
        counters[COUNT_EVENTS] += 1
        n_old = n_c
        for a in range(n_c):
            old[a] = contacts[a]
        n_c = _touching(px, py, pz, r, centers, radii, grid_sizes, layout, head, next_in_cell,
                        wall_normals, wall_offsets, contacts)
        if n_c < 0:
            state = FAILED
            continue
        if pz - r <= TOUCH_TOL * r:
            pz = max(pz, r)
            for a in range(min(n_c, 3)):
                supports[a] = contacts[a]
            state = ON_BOTTOM
            continue
        for a in range(n_c):
            cid = contacts[a]
            if cid >= 0:
                dx, dy, dz = px - centers[cid, 0], py - centers[cid, 1], pz - centers[cid, 2]
                d = math.sqrt(dx * dx + dy * dy + dz * dz)
                normals[a, 0], normals[a, 1], normals[a, 2] = dx / d, dy / d, dz / d
            else:
                w = _wall_index(cid)
                normals[a, 0], normals[a, 1], normals[a, 2] = (
                    wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2])
        # Adhesion test of eq. (3) at the first touch of each new support.
        for a in range(n_c):
            cid = contacts[a]
            if state == _MOVING and not _member(cid, old, n_old):
                k = adhesion_coefficient(r, cid, radii, adhesion)
                if sticks(k, normals[a, 2]):
                    supports[0] = cid
                    n_sup = 1
                    for b in range(n_c):
                        if contacts[b] != cid and n_sup < 3:
                            supports[n_sup] = contacts[b]
                            n_sup += 1
                    state = STUCK
        if state != _MOVING:
            continue
        # Impact: the velocity projected onto the admissible cone of every contact.
        wx, wy, wz, _ = project_velocity(normals, n_c, vx, vy, vz)
        if wx != vx or wy != vy or wz != vz:
            icounters[COUNT_IMPACTS] += 1
        vx, vy, vz = wx, wy, wz
        # Inelastic collapse onto a groove or a pocket: a contact left at a rate below
        # collapse_rate sqrt(g r) would be hit again and again at ever shorter intervals; it is
        # kept instead (its normal velocity removed too: n . v <= 0 added as the row -n).
        n_rows = n_c
        collapse_tol = collapse_rate * math.sqrt(g * r)
        for a in range(n_c):
            rate = normals[a, 0] * vx + normals[a, 1] * vy + normals[a, 2] * vz
            if 0.0 < rate <= collapse_tol and n_rows < MAX_CONTACTS:
                normals[n_rows, 0] = -normals[a, 0]
                normals[n_rows, 1] = -normals[a, 1]
                normals[n_rows, 2] = -normals[a, 2]
                n_rows += 1
        if n_rows > n_c:
            icounters[COUNT_COLLAPSE] += 1
            vx, vy, vz, _ = project_velocity(normals, n_rows, vx, vy, vz)
        v2 = vx * vx + vy * vy + vz * vz
        if v2 <= REST_SPEED * REST_SPEED * g * r:
            vx, vy, vz, v2 = 0.0, 0.0, 0.0, 0.0
        # Rest: statically stable on the contacts with (almost) no kinetic energy left.
        if n_c >= 3 and 0.5 * v2 <= rest_energy * g * r:
            m, a0, a1, a2, _, _, _, _, _, _ = solve_supports(normals, n_c, 0)
            if m == REST:
                supports[0], supports[1], supports[2] = contacts[a0], contacts[a1], contacts[a2]
                icounters[COUNT_REST_RULE] += v2 > 0.0
                state = RESTED
                continue
        excluded = 0
        separating = 0
        rate_tol = SEPARATION_TOL * (math.sqrt(v2) + math.sqrt(g * r))
        for a in range(n_c):
            cid = contacts[a]
            if normals[a, 0] * vx + normals[a, 1] * vy + normals[a, 2] * vz > rate_tol:
                separating |= 1 << a
            curv[a] = v2 / (r + radii[cid]) if cid >= 0 else 0.0
            pull[a] = g * adhesion_coefficient(r, cid, radii, adhesion) if cid >= 0 else 0.0
            if cid == lifted:
                excluded |= 1 << a
        lifted = NO_SUPPORT - 100
        m, i0, i1, i2, ax, ay, az = carrying_supports(normals, n_c, curv, pull, g, excluded,
                                                      separating)
        if m < 0:
            state = FAILED
            continue
        if (m == 1 or m == 2) and contacts[i0] < 0 and (m == 1 or contacts[i1] < 0):
            # Only side walls carry (holding it by their pulls, f_k = 0): a flight along them.
            m, ax, ay, az = 0, 0.0, 0.0, -g
        if m == 3:
            # At rest on three contacts that hold it only with their adhesion pulls (eq. 5; the
            # rest rule above found it not statically stable on their pushes): held by
            # adhesion, recorded as stuck to the first.
            supports[0], supports[1], supports[2] = contacts[i0], contacts[i1], contacts[i2]
            icounters[COUNT_HELD] += 1
            state = STUCK
            continue
        if m == 0:
            # Flight to the floor, a wall or a sphere. Every contact here is one the support
            # problem let go: the flight takes its word for the rate and the normal acceleration
            # (released), so that a normal acceleration within CARRY_TOL g of zero cannot close
            # the flight at t = 0 event after event.
            best_t = plane_touch_time(px, py, pz, vx, vy, vz, g, 0.0, 0.0, 1.0, 0.0, r, np.inf,
                                      False)
            for w in range(N_WALLS):
                t = plane_touch_time(px, py, pz, vx, vy, vz, g, wall_normals[w, 0],
                                     wall_normals[w, 1], wall_normals[w, 2], wall_offsets[w], r,
                                     best_t, _member(_wall_id(w), contacts, n_c))
                best_t = min(best_t, t)
            best_t, _ = _flight_sphere_event(px, py, pz, vx, vy, vz, g, r, best_t, centers,
                                             radii, grid_sizes, layout, head, next_in_cell,
                                             contacts, n_c)
            px, py, pz, vx, vy, vz = flight_state(px, py, pz, vx, vy, vz, g, best_t)
            continue
        first = contacts[i0]
        second = contacts[i1] if m == 2 else NO_SUPPORT
        sphere = first if first >= 0 else second
        cx, cy, cz = centers[sphere, 0], centers[sphere, 1], centers[sphere, 2]
        speed = math.sqrt(v2)
        gx, gy, gz = 0.0, 0.0, 0.0  # the groove's axis (m == 2)
        if m == 1:
            # One support: the vertical plane through the normal holds the path if v does.
            n0x, n0y, n0z = normals[i0, 0], normals[i0, 1], normals[i0, 2]
            ex, ey = -n0y, n0x  # e_z x n, horizontal
            en = math.sqrt(ex * ex + ey * ey)
            side = (vx * ex + vy * ey) / en if en > 1e-12 else 0.0
            if speed > 0.0 and abs(side) > PLANAR_TOL * speed:
                # A spherical pendulum: integrate, with the obstacles within reach of the path
                # up to a horizon. The centre moves at most v_max t (v_max: the speed at the
                # support's lowest point), so a horizon of travel / v_max keeps it within
                # travel of p; travel starts at SLIDE_TRAVEL r and is halved while more than
                # OBSTACLE_CAPACITY spheres are within reach (a coarse sphere among fines: the
                # whole sphere |x - c| = rho held over 10,000 of them in Fig. 4's bed).
                rho = r + radii[first]
                v_max = math.sqrt(v2 + 2.0 * g * (pz - cz + rho))
                travel = SLIDE_TRAVEL * r
                n_obst = -1
                while n_obst < 0:
                    n_obst = _gather_obstacles(cx, cy, cz, rho, px, py, pz, travel, first, r,
                                               centers, radii, grid_sizes, layout, head,
                                               next_in_cell, obst_centers, obst_rr)
                    if n_obst < 0:
                        travel *= 0.5
                horizon = min(1000.0 * math.sqrt(rho / g), travel / v_max)
                for q in range(n_obst + N_WALLS):
                    touching[q] = False
                for w in range(N_WALLS):
                    touching[n_obst + w] = _member(_wall_id(w), contacts, n_c)
                for q in range(n_obst):
                    dx = px - obst_centers[q, 0]
                    dy = py - obst_centers[q, 1]
                    dz = pz - obst_centers[q, 2]
                    touching[q] = math.sqrt(dx * dx + dy * dy + dz * dz) - obst_rr[q] <= (
                        TOUCH_TOL * r)
                icounters[COUNT_PENDULUM] += 1
                t, px, py, pz, vx, vy, vz, kind, _ = slide_on_sphere(
                    px, py, pz, vx, vy, vz, cx, cy, cz, rho, g, pull[i0] / g, 0.0, r,
                    horizon, obst_centers, obst_rr, n_obst, wall_normals,
                    wall_offsets, N_WALLS, touching, SLIDE_TOL)
                if kind == EVENT_LIFT_OFF:
                    icounters[COUNT_LIFT_OFFS] += 1
                    lifted = first
                elif kind == EVENT_FAILED:
                    state = FAILED
                continue
            qx, qy, qz = cx, cy, cz
            rho = r + radii[first]
            ux, uy, uz = n0x, n0y, n0z
            if speed > 0.0:
                tx = vx - (side * ex / en if en > 1e-12 else 0.0)
                ty = vy - (side * ey / en if en > 1e-12 else 0.0)
                tz = vz
            else:
                tx, ty, tz = ax, ay, az  # from rest: along the acceleration (steepest descent)
        else:
            # Groove: the circle about the axis through the two supports (or the wall normal).
            if first >= 0 and second >= 0:
                gx, gy, gz = (centers[second, 0] - cx, centers[second, 1] - cy,
                              centers[second, 2] - cz)
            else:
                w = _wall_index(first if first < 0 else second)
                gx, gy, gz = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
            gn = math.sqrt(gx * gx + gy * gy + gz * gz)
            gx, gy, gz = gx / gn, gy / gn, gz / gn
            along = (px - cx) * gx + (py - cy) * gy + (pz - cz) * gz
            qx, qy, qz = cx + along * gx, cy + along * gy, cz + along * gz
            ux, uy, uz = px - qx, py - qy, pz - qz
            rho = math.sqrt(ux * ux + uy * uy + uz * uz)
            ux, uy, uz = ux / rho, uy / rho, uz / rho
            tx, ty, tz = gy * uz - gz * uy, gz * ux - gx * uz, gx * uy - gy * ux
            direction = (vx * tx + vy * ty + vz * tz) if speed > 0.0 else (
                ax * tx + ay * ty + az * tz)
            if direction < 0.0:
                tx, ty, tz = -tx, -ty, -tz
        tn = math.sqrt(tx * tx + ty * ty + tz * tz)
        if speed == 0.0 and (tn if m == 1 else abs(ax * tx + ay * ty + az * tz)) <= (
                CARRY_TOL * g):
            # An unstable equilibrium (on top of a support or of a groove circle, at rest): it
            # leaves away from the contacts that carry no load (a wall whose plane holds the
            # centres), as the quasi-static model does, else in a random direction from the
            # packing's stream (deposition._tie_direction).
            ox, oy, oz = 0.0, 0.0, 0.0
            for a in range(n_c):
                if a != i0 and not (m == 2 and a == i1):
                    ox += normals[a, 0]
                    oy += normals[a, 1]
                    oz += normals[a, 2]
            tx, ty, tz, decided = _tie_direction(m, ux, uy, uz, gx, gy, gz, ox, oy, oz, 0.0)
            if not decided:
                counters[COUNT_RANDOM_TIES] += 1
                tx, ty, tz, _ = _tie_direction(m, ux, uy, uz, gx, gy, gz, ox, oy, oz,
                                               rng.random())
        dot = tx * ux + ty * uy + tz * uz
        tx, ty, tz = tx - dot * ux, ty - dot * uy, tz - dot * uz
        tn = math.sqrt(tx * tx + ty * ty + tz * tz)
        wx, wy, wz = tx / tn, ty / tn, tz / tn
        # A wall the sphere touches while the circle runs along it within rounding (the
        # support's centre in the same wall plane) gets the circle exactly parallel to it, as in
        # the quasi-static model: else the drift closes on the wall at s ~ 1e-6, event after
        # event.
        # The circle's start vector u is first put into the wall plane when that moves the
        # start point by at most WALL_SNAP_U_INERTIAL r (the support's centre may lie 1e-13 off
        # the plane, so that |n . u| ~ 1e-11 is beyond wall_parallel's 1e-12).
        for w in range(N_WALLS):
            nu = wall_normals[w, 0] * ux + wall_normals[w, 1] * uy + wall_normals[w, 2] * uz
            if (nu != 0.0 and abs(nu) * rho <= WALL_SNAP_U_INERTIAL * r
                    and abs(wall_gap(wall_normals, wall_offsets, w, px, py, pz, r)) <= (
                        TOUCH_TOL * r)):
                ux, uy, uz = (ux - nu * wall_normals[w, 0], uy - nu * wall_normals[w, 1],
                              uz - nu * wall_normals[w, 2])
                un = math.sqrt(ux * ux + uy * uy + uz * uz)
                ux, uy, uz = ux / un, uy / un, uz / un
            ux, uy, uz, wx, wy, wz = wall_parallel(wall_normals, wall_offsets, w, px, py, pz, r,
                                                   ux, uy, uz, wx, wy, wz)
        # Events along the circle: turning point and lift-off, floor, walls, spheres.
        d_s, a_s, b_s = speed2_coefficients(v2, g, rho, uz, wz)
        if m == 1:
            d0, a0, b0 = single_reaction_coefficients(v2, g, pull[i0] / g, rho, uz, wz)
            d1, a1, b1 = 0.0, 0.0, 0.0
        else:
            if first >= 0:
                al0, be0 = groove_normal_terms(qx, qy, qz, gx, gy, gz, rho, cx, cy, cz,
                                               r + radii[first])
            else:
                al0, be0 = 0.0, 1.0
            if second >= 0:
                al1, be1 = groove_normal_terms(qx, qy, qz, gx, gy, gz, rho, centers[second, 0],
                                               centers[second, 1], centers[second, 2],
                                               r + radii[second])
            else:
                al1, be1 = 0.0, 1.0
            d0, a0, b0, d1, a1, b1 = groove_reaction_coefficients(
                v2, g, rho, uz, wz, gz, al0, be0, pull[i0] / g, al1, be1, pull[i1] / g)
        best_s, kind, who = circle_first_event(v2, g, rho, TWO_PI, d_s, a_s, b_s, m, d0, a0, b0,
                                               d1, a1, b1)
        s = entering_root(qz - r, rho * uz, rho * wz, best_s, 1e-12 * r, 0.0)
        if s < best_s:
            best_s, kind = s, EVENT_NONE
        for w in range(N_WALLS):
            cid = _wall_id(w)
            if cid == first or cid == second:  # noqa: SIM109 (scalar compares in numba)
                continue
            skip = RELEASE_SKIP if _member(cid, contacts, n_c) else 0.0
            dd, aa, bb = wall_arc_coefficients(wall_normals, wall_offsets, w, qx, qy, qz, rho,
                                               ux, uy, uz, wx, wy, wz, r)
            s = entering_root(dd, aa, bb, best_s, 1e-12 * r, skip)
            if s < best_s:
                best_s, kind = s, EVENT_NONE
        # The other contacts at this point: their roots at s = 0 are skipped. (old is free: the
        # next event copies these contacts into it.)
        released = old
        n_released = 0
        for a in range(n_c):
            if contacts[a] != first and contacts[a] != second and contacts[a] >= 0:
                released[n_released] = contacts[a]
                n_released += 1
        s, hit = _arc_sphere_event(
            qx, qy, qz, rho, ux, uy, uz, wx, wy, wz, r, best_s,
            first if first >= 0 else NO_SUPPORT, second if second >= 0 else NO_SUPPORT,
            released, n_released, centers, radii, grid_sizes, layout, head, next_in_cell)
        if hit >= 0 and s <= best_s:
            best_s, kind = s, EVENT_NONE
        px, py, pz, vx, vy, vz = circle_state(qx, qy, qz, rho, ux, uy, uz, wx, wy, wz, v2, g,
                                              best_s)
        if kind == EVENT_TURN:
            icounters[COUNT_TURNS] += 1
            vx, vy, vz = 0.0, 0.0, 0.0
        elif kind == EVENT_LIFT_OFF:
            icounters[COUNT_LIFT_OFFS] += 1
            lifted = first if who == 0 else second
    if state == _MOVING:
        state = FAILED
    counters[COUNT_FAILED_SPHERE] += state == FAILED
    final[0], final[1], final[2] = px, py, pz
    return state
