"""Frictionless constrained motion on one support or in the groove of two, with inertia.

A sphere sliding on supports moves under gravity, the support reactions and the adhesion pull of
eq. (5), K m g towards each support. Per unit mass and with n_k the contact normal (support to
moving centre), the net normal force of support k is f_k = N_k / m - K_k g, where N_k >= 0 is the
contact's push: the sphere lifts off support k where N_k falls to zero. The adhesion pull, of
constant size along the centre line, does no work on a path at constant distance from the
support, so without drag the energy |v|^2 / 2 + g z is conserved.

Circle paths are exact. On one support with the velocity in the vertical plane through the
normal (from rest in particular) the path is a great circle in that plane (a planar pendulum);
in the groove of two supports it is the groove circle about their axis (one degree of freedom).
Along a circle Q + rho (cos s u + sin s w), started at s = 0 with speed v0 along w, energy gives
v^2(s) = v0^2 + 2 g rho (u_z - cos s u_z - sin s w_z), and the normal forces follow from the
centripetal balance; all are of the form D + A cos s + B sin s, like the contact gaps, so every
event (lift-off, turning point, contact) is the first root of a sinusoid (geometry.entering_root).
Time plays no part in where the sphere goes, only in drag.

On one support with a sideways velocity the path is a spherical pendulum: slide_on_sphere
integrates it in Cartesian form, with the constraint force that keeps |x - c| = rho, by RK4 with
step doubling (error control, Richardson extrapolation), projected back after each step onto the
sphere, the tangent plane and (without drag) the energy. Events are located by bisection on the
step, and a step is never longer than the time in which a lower bound of any obstacle's gap (its
value, rate and curvature bound) can reach zero, so no contact is stepped over.
"""

import math

from packbed.kernels.geometry import entering_root
from packbed.kernels.jit import kernel

# Outcomes of a circle path or of slide_on_sphere.
EVENT_NONE = 0  # reached s_max / t_max
EVENT_TURN = 1  # the speed fell to zero on a circle: the motion reverses
EVENT_LIFT_OFF = 2  # a support's push N_k fell to zero
EVENT_SPHERE = 3  # touched an obstacle sphere
EVENT_PLANE = 4  # touched a plane (a side wall)
EVENT_FLOOR = 5  # touched the floor
EVENT_FAILED = -1  # the integrator gave up (step budget)
_RUNNING = -2  # slide_on_sphere's state while no event is found

# Root tolerances of the sinusoids, relative to their natural scales (g; v^2 against g rho).
SINUSOID_TOL = 1e-12
# The turning-point root at s = 0 when starting from rest is skipped below this angle.
START_SKIP = 1e-9
# Integrator defaults: local error per step (positions in rho, velocities in sqrt(g rho)), the
# step budget, and the bisection depth of event location.
SLIDE_TOL = 1e-11
# A gap within CONTACT_TOL (relative to the contact distance) is a touch.
CONTACT_TOL = 1e-12
MAX_STEPS = 200_000
MAX_BISECT = 80


@kernel
def speed2_coefficients(v0sq, g, rho, uz, wz):
    """(D, A, B) of v^2(s) = D + A cos s + B sin s along a circle of radius rho (energy)."""
    return v0sq + 2.0 * g * rho * uz, -2.0 * g * rho * uz, -2.0 * g * rho * wz


@kernel
def single_reaction_coefficients(v0sq, g, k, rho, uz, wz):
    """(D, A, B) of N(s) / m on one support along a great circle about its centre.

    Radially, -v^2 / rho = -g n_z + f with f = N / m - K g, so N / m = g (n_z + K) - v^2 / rho and
    n_z = cos s u_z + sin s w_z. From rest at the top (u = e_z) N / m = g (3 cos s - 2 + K): the
    sphere lifts off at cos(theta) = (2 - K) / 3 (2 / 3 without adhesion).
    """
    d, a, b = speed2_coefficients(v0sq, g, rho, uz, wz)
    return g * k - d / rho, g * uz - a / rho, g * wz - b / rho


@kernel
def groove_normal_terms(qx, qy, qz, ax, ay, az, rho, cx, cy, cz, dist):
    """(alpha, beta) with the normal of a sphere support n = alpha e_rho + beta a on the groove
    circle of centre Q, unit axis a and radius rho (dist: the contact distance r + R). A planar
    wall whose normal is the axis has alpha = 0, beta = 1."""
    return rho / dist, ((qx - cx) * ax + (qy - cy) * ay + (qz - cz) * az) / dist


@kernel
def groove_reaction_coefficients(v0sq, g, rho, uz, wz, az, alpha0, beta0, k0, alpha1, beta1, k1):
    """(D0, A0, B0, D1, A1, B1): N_k(s) / m of the two supports of a groove along its circle.

    The net normal forces f_k = N_k / m - K_k g balance, across the path, the centripetal
    acceleration and gravity: f0 alpha0 + f1 alpha1 = g e_rho,z - v^2 / rho (radially) and
    f0 beta0 + f1 beta1 = g a_z (along the axis), with e_rho,z = cos s u_z + sin s w_z.
    """
    d, a, b = speed2_coefficients(v0sq, g, rho, uz, wz)
    # Radial right-hand side R(s) = g e_rho,z - v^2 / rho; axial one g a_z (constant).
    rd, ra, rb = -d / rho, g * uz - a / rho, g * wz - b / rho
    axial = g * az
    det = alpha0 * beta1 - alpha1 * beta0
    return (
        (rd * beta1 - alpha1 * axial) / det + k0 * g,
        ra * beta1 / det,
        rb * beta1 / det,
        (alpha0 * axial - beta0 * rd) / det + k1 * g,
        -beta0 * ra / det,
        -beta0 * rb / det,
    )


@kernel
def circle_first_event(v0sq, g, rho, s_max, d_speed, a_speed, b_speed, n_supports, d0, a0, b0,
                       d1, a1, b1):
    """First of the turning point (v^2 falls to zero) and a lift-off (N_k falls to zero) on a
    circle path before s_max: (s, kind, k), kind EVENT_TURN, EVENT_LIFT_OFF (support k) or
    EVENT_NONE (s = s_max). The sinusoids come from speed2_coefficients and
    single_/groove_reaction_coefficients (n_supports = 1 or 2)."""
    best, kind, who = s_max, EVENT_NONE, -1
    skip = START_SKIP if v0sq <= SINUSOID_TOL * g * rho else 0.0
    s = entering_root(d_speed, a_speed, b_speed, best, SINUSOID_TOL * g * rho, skip)
    if s < best:
        best, kind = s, EVENT_TURN
    s = entering_root(d0, a0, b0, best, SINUSOID_TOL * g, 0.0)
    if s < best:
        best, kind, who = s, EVENT_LIFT_OFF, 0
    if n_supports == 2:
        s = entering_root(d1, a1, b1, best, SINUSOID_TOL * g, 0.0)
        if s < best:
            best, kind, who = s, EVENT_LIFT_OFF, 1
    return best, kind, who


@kernel
def circle_state(qx, qy, qz, rho, ux, uy, uz, wx, wy, wz, v0sq, g, s):
    """Position and velocity at angle s on the circle path (speed from energy, along the
    tangent -sin s u + cos s w; zero past a turning point)."""
    c, n = math.cos(s), math.sin(s)
    v2 = v0sq + 2.0 * g * rho * (uz - c * uz - n * wz)
    speed = math.sqrt(max(v2, 0.0))
    return (
        qx + rho * (c * ux + n * wx),
        qy + rho * (c * uy + n * wy),
        qz + rho * (c * uz + n * wz),
        speed * (c * wx - n * ux),
        speed * (c * wy - n * uy),
        speed * (c * wz - n * uz),
    )


@kernel
def circle_sphere_coefficients(qx, qy, qz, rho, ux, uy, uz, wx, wy, wz, cx, cy, cz, rr):
    """(D, A, B) of |p(s) - c|^2 - rr^2 along the circle, for an obstacle centred at c."""
    dx, dy, dz = qx - cx, qy - cy, qz - cz
    return (
        dx * dx + dy * dy + dz * dz + rho * rho - rr * rr,
        2.0 * rho * (ux * dx + uy * dy + uz * dz),
        2.0 * rho * (wx * dx + wy * dy + wz * dz),
    )


@kernel
def circle_contact(qx, qy, qz, rho, ux, uy, uz, wx, wy, wz, r, s_max, centers, rr, n_spheres,
                   plane_normals, plane_offsets, n_planes):
    """First contact along the circle path before s_max with one of the obstacle spheres
    (centres, contact distances rr), planes (gap n . p - o - r) or the floor z = r:
    (s, kind, index) with kind EVENT_SPHERE, EVENT_PLANE, EVENT_FLOOR or EVENT_NONE. Contacts
    already touching and not closing at s = 0 (supports just left) are not events; the circle's
    own supports are not passed (their gap is zero all along)."""
    best, kind, who = s_max, EVENT_NONE, -1
    s = entering_root(qz - r, rho * uz, rho * wz, best, 1e-12 * r, START_SKIP)
    if s < best:
        best, kind = s, EVENT_FLOOR
    for p in range(n_planes):
        nx, ny, nz = plane_normals[p, 0], plane_normals[p, 1], plane_normals[p, 2]
        d = nx * qx + ny * qy + nz * qz - plane_offsets[p] - r
        a = rho * (nx * ux + ny * uy + nz * uz)
        b = rho * (nx * wx + ny * wy + nz * wz)
        s = entering_root(d, a, b, best, 1e-12 * r, START_SKIP)
        if s < best:
            best, kind, who = s, EVENT_PLANE, p
    for j in range(n_spheres):
        d, a, b = circle_sphere_coefficients(
            qx, qy, qz, rho, ux, uy, uz, wx, wy, wz, centers[j, 0], centers[j, 1], centers[j, 2],
            rr[j]
        )
        s = entering_root(d, a, b, best, 1e-12 * rr[j] * rr[j], START_SKIP)
        if s < best:
            best, kind, who = s, EVENT_SPHERE, j
    return best, kind, who


@kernel
def _pendulum_rhs(x, y, z, vx, vy, vz, g, rho, inv_tau):
    """Acceleration on the sphere |x| = rho about the support: gravity, drag -v / tau and the
    constraint's net normal force f n with f = g n_z + (v . n) / tau - |v|^2 / rho."""
    dist = math.sqrt(x * x + y * y + z * z)
    nx, ny, nz = x / dist, y / dist, z / dist
    v2 = vx * vx + vy * vy + vz * vz
    f = g * nz + inv_tau * (vx * nx + vy * ny + vz * nz) - v2 / rho
    return (
        -inv_tau * vx + f * nx,
        -inv_tau * vy + f * ny,
        -g - inv_tau * vz + f * nz,
    )


@kernel
def _rk4(x, y, z, vx, vy, vz, g, rho, inv_tau, h):
    """One classical RK4 step of the pendulum equations."""
    a1x, a1y, a1z = _pendulum_rhs(x, y, z, vx, vy, vz, g, rho, inv_tau)
    h2 = 0.5 * h
    x2, y2, z2 = x + h2 * vx, y + h2 * vy, z + h2 * vz
    u2x, u2y, u2z = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
    a2x, a2y, a2z = _pendulum_rhs(x2, y2, z2, u2x, u2y, u2z, g, rho, inv_tau)
    x3, y3, z3 = x + h2 * u2x, y + h2 * u2y, z + h2 * u2z
    u3x, u3y, u3z = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
    a3x, a3y, a3z = _pendulum_rhs(x3, y3, z3, u3x, u3y, u3z, g, rho, inv_tau)
    x4, y4, z4 = x + h * u3x, y + h * u3y, z + h * u3z
    u4x, u4y, u4z = vx + h * a3x, vy + h * a3y, vz + h * a3z
    a4x, a4y, a4z = _pendulum_rhs(x4, y4, z4, u4x, u4y, u4z, g, rho, inv_tau)
    s = h / 6.0
    return (
        x + s * (vx + 2.0 * u2x + 2.0 * u3x + u4x),
        y + s * (vy + 2.0 * u2y + 2.0 * u3y + u4y),
        z + s * (vz + 2.0 * u2z + 2.0 * u3z + u4z),
        vx + s * (a1x + 2.0 * a2x + 2.0 * a3x + a4x),
        vy + s * (a1y + 2.0 * a2y + 2.0 * a3y + a4y),
        vz + s * (a1z + 2.0 * a2z + 2.0 * a3z + a4z),
    )


@kernel
def _project_state(x, y, z, vx, vy, vz, rho, g, energy):
    """Back onto the constraint: |x| = rho, v tangent, and (energy >= 0, no drag) |v|^2 / 2 + g z
    equal to energy (z relative to the support's centre)."""
    dist = math.sqrt(x * x + y * y + z * z)
    nx, ny, nz = x / dist, y / dist, z / dist
    x, y, z = rho * nx, rho * ny, rho * nz
    vn = vx * nx + vy * ny + vz * nz
    vx, vy, vz = vx - vn * nx, vy - vn * ny, vz - vn * nz
    if energy >= 0.0:
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        target = math.sqrt(max(2.0 * (energy - g * z), 0.0))
        if speed > 0.0:
            scale = target / speed
            vx, vy, vz = vx * scale, vy * scale, vz * scale
    return x, y, z, vx, vy, vz


@kernel
def _doubled_step(x, y, z, vx, vy, vz, g, rho, inv_tau, h, energy):
    """Two half steps with Richardson extrapolation against one full step, projected: returns
    the new state, the midpoint state and the scaled local error estimate."""
    f = _rk4(x, y, z, vx, vy, vz, g, rho, inv_tau, h)
    m = _rk4(x, y, z, vx, vy, vz, g, rho, inv_tau, 0.5 * h)
    e = _rk4(m[0], m[1], m[2], m[3], m[4], m[5], g, rho, inv_tau, 0.5 * h)
    v_scale = math.sqrt(g * rho)
    err = 0.0
    for q in range(3):
        err = max(err, abs(e[q] - f[q]) / rho, abs(e[q + 3] - f[q + 3]) / v_scale)
    err /= 15.0
    new = _project_state(
        e[0] + (e[0] - f[0]) / 15.0,
        e[1] + (e[1] - f[1]) / 15.0,
        e[2] + (e[2] - f[2]) / 15.0,
        e[3] + (e[3] - f[3]) / 15.0,
        e[4] + (e[4] - f[4]) / 15.0,
        e[5] + (e[5] - f[5]) / 15.0,
        rho,
        g,
        energy,
    )
    mid = _project_state(m[0], m[1], m[2], m[3], m[4], m[5], rho, g, energy)
    return new, mid, err


@kernel
def _first_violation(state, x0, y0, z0, cx, cy, cz, rho, g, k, r, centers, rr, n_spheres,
                     plane_normals, plane_offsets, n_planes, touching):
    """The most violated event at a state (relative to the support), as (kind, index, value):
    a negative push N (lift-off), or a gap to an obstacle, a plane or the floor within
    CONTACT_TOL of its contact distance (a touch: the safe steps only approach a contact from
    outside, so a strict overlap would never come); kind EVENT_NONE if none. Obstacles flagged
    in touching (in contact at the path's start x0: supports just left) count only once they
    close by more than CONTACT_TOL past their gap there, or past contact if that was positive:
    one the caller found touching within its own tolerance, overlapping by more than
    CONTACT_TOL, was an event at t = 0 of every slide (a fine sphere on a coarse one in Fig. 4's
    bed, K = 0, sphere 94,263: 8e-12 of rr, within check()'s 1e-9 of the smaller radius)."""
    x, y, z, vx, vy, vz = state
    px, py, pz = cx + x, cy + y, cz + z
    v2 = vx * vx + vy * vy + vz * vz
    push = g * (z / rho + k) - v2 / rho
    kind, who, worst = EVENT_NONE, -1, 0.0
    if push < 0.0:
        kind, worst = EVENT_LIFT_OFF, push / g
    value = (pz - r) / r - CONTACT_TOL
    if value < worst:
        kind, who, worst = EVENT_FLOOR, -1, value
    for p in range(n_planes):
        nx, ny, nz = plane_normals[p, 0], plane_normals[p, 1], plane_normals[p, 2]
        gap = (nx * px + ny * py + nz * pz - plane_offsets[p] - r) / r
        value = gap - CONTACT_TOL
        if touching[n_spheres + p]:
            gap0 = (nx * x0 + ny * y0 + nz * z0 - plane_offsets[p] - r) / r
            value = gap - min(gap0, 0.0) + CONTACT_TOL
        if value < worst:
            kind, who, worst = EVENT_PLANE, p, value
    for j in range(n_spheres):
        dx, dy, dz = px - centers[j, 0], py - centers[j, 1], pz - centers[j, 2]
        gap = (math.sqrt(dx * dx + dy * dy + dz * dz) - rr[j]) / rr[j]
        value = gap - CONTACT_TOL
        if touching[j]:
            dx, dy, dz = x0 - centers[j, 0], y0 - centers[j, 1], z0 - centers[j, 2]
            gap0 = (math.sqrt(dx * dx + dy * dy + dz * dz) - rr[j]) / rr[j]
            value = gap - min(gap0, 0.0) + CONTACT_TOL
        if value < worst:
            kind, who, worst = EVENT_SPHERE, j, value
    return kind, who, worst


@kernel
def slide_on_sphere(px, py, pz, vx, vy, vz, cx, cy, cz, rho, g, k, tau, r, t_max, centers, rr,
                    n_spheres, plane_normals, plane_offsets, n_planes, touching, tol):
    """Slide on one support (centre c, contact distance rho) from (p, v) until the first event.

    Frictionless, under gravity g, the adhesion pull k g and (tau > 0) drag of relaxation time
    tau; the obstacles are spheres (centres, contact distances rr), planes (gap n . p - o - r)
    and the floor z = r. touching[:n_spheres + n_planes] flags obstacles in contact at the start
    (supports just left): they are events only once the path closes on them. Returns
    (t, x, y, z, vx, vy, vz, kind, index): the state at the event, from the side where no gap is
    negative and the push is not (lift-off, EVENT_SPHERE / EVENT_PLANE with the obstacle's
    index, EVENT_FLOOR), EVENT_NONE at t_max, EVENT_FAILED past MAX_STEPS. tol is the local error
    per step (SLIDE_TOL by default; positions in units of rho, velocities of sqrt(g rho)).
    """
    inv_tau = 1.0 / tau if tau > 0.0 else 0.0
    state = _project_state(px - cx, py - cy, pz - cz, vx, vy, vz, rho, g, -1.0)
    x0, y0, z0 = cx + state[0], cy + state[1], cz + state[2]  # the start, on the support
    energy = -1.0  # no energy projection with drag
    if tau <= 0.0:
        energy = 0.5 * (state[3] ** 2 + state[4] ** 2 + state[5] ** 2) + g * state[2]
    # Bounds over the whole path (drag and the constraint only take energy away): speed, and
    # the acceleration |a_free| + |f|, for the step limit that no contact can pass.
    v_max = math.sqrt(vx * vx + vy * vy + vz * vz + 2.0 * g * (state[2] + rho))
    a_max = 2.0 * (g + inv_tau * v_max) + v_max * v_max / rho
    t = 0.0
    h = 0.05 * math.sqrt(rho / g)
    # One way out (no early return or break): see docs/architecture.md on reference counts.
    kind, who = _RUNNING, -1
    n_steps = 0
    while kind == _RUNNING and n_steps < MAX_STEPS:
        n_steps += 1
        if t >= t_max:
            kind = EVENT_NONE
            continue
        # Step limit: no obstacle clear of contact can be reached within it.
        h_safe = t_max - t
        sx, sy, sz = cx + state[0], cy + state[1], cz + state[2]
        for j in range(n_spheres):
            dx, dy, dz = sx - centers[j, 0], sy - centers[j, 1], sz - centers[j, 2]
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            gap = dist - rr[j]
            if touching[j] and gap <= 1e-9 * rr[j]:
                continue
            rate = (dx * state[3] + dy * state[4] + dz * state[5]) / dist
            m = a_max + v_max * v_max / rr[j]
            h_safe = min(h_safe, (rate + math.sqrt(rate * rate + 2.0 * m * max(gap, 0.0))) / m)
        for p in range(n_planes):
            nx, ny, nz = plane_normals[p, 0], plane_normals[p, 1], plane_normals[p, 2]
            gap = nx * sx + ny * sy + nz * sz - plane_offsets[p] - r
            if touching[n_spheres + p] and gap <= 1e-9 * r:
                continue
            rate = nx * state[3] + ny * state[4] + nz * state[5]
            h_safe = min(h_safe, (rate + math.sqrt(rate * rate + 2.0 * a_max * max(gap, 0.0)))
                         / a_max)
        gap = sz - r
        h_safe = min(h_safe, (state[5] + math.sqrt(state[5] ** 2 + 2.0 * a_max * max(gap, 0.0)))
                     / a_max)
        step = min(h, h_safe)
        if step <= 0.0:
            step = 1e-15 * math.sqrt(rho / g)
        new, mid, err = _doubled_step(
            state[0], state[1], state[2], state[3], state[4], state[5], g, rho, inv_tau, step,
            energy
        )
        if err > tol:
            h = step * max(0.1, 0.9 * (tol / err) ** 0.2)
            continue
        end_kind, end_who, _ = _first_violation(
            new, x0, y0, z0, cx, cy, cz, rho, g, k, r, centers, rr, n_spheres, plane_normals,
            plane_offsets, n_planes, touching
        )
        mid_kind, mid_who, _ = _first_violation(
            mid, x0, y0, z0, cx, cy, cz, rho, g, k, r, centers, rr, n_spheres, plane_normals,
            plane_offsets, n_planes, touching
        )
        if end_kind == EVENT_NONE and mid_kind == EVENT_NONE:
            state = new
            t += step
            h = step * min(4.0, 0.9 * (tol / max(err, 1e-300)) ** 0.2) if step == h else h
            continue
        # Locate the event: the largest sub-step with no violation, by bisection (from the
        # midpoint if the violation was there: in and out again within the step).
        lo, hi = 0.0, step
        kind, who = end_kind, end_who
        if mid_kind != EVENT_NONE:
            hi, kind, who = 0.5 * step, mid_kind, mid_who
        good = state
        for _ in range(MAX_BISECT):
            sub = 0.5 * (lo + hi)
            if sub <= lo or sub >= hi:
                continue
            trial, _, _ = _doubled_step(
                state[0], state[1], state[2], state[3], state[4], state[5], g, rho, inv_tau, sub,
                energy
            )
            trial_kind, trial_who, _ = _first_violation(
                trial, x0, y0, z0, cx, cy, cz, rho, g, k, r, centers, rr, n_spheres, plane_normals,
                plane_offsets, n_planes, touching
            )
            if trial_kind == EVENT_NONE:
                lo, good = sub, trial
            else:
                hi, kind, who = sub, trial_kind, trial_who
        state = good
        t += lo
    if kind == _RUNNING:
        kind = EVENT_FAILED
    return (t, cx + state[0], cy + state[1], cz + state[2], state[3], state[4], state[5], kind,
            who)
