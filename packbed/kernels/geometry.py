"""Analytic geometry of the deposition motion: sinusoid roots and the support (force) problem.

Every path of a moving sphere is a vertical segment or an arc of a circle
p(s) = Q + rho (cos s u + sin s v). Along an arc, the gap to a sphere, a wall or the floor, and the
normal force on a support are all of the form h(s) = D + A cos s + B sin s, so each event is the
first root of such a sinusoid, found in closed form (no time stepping).
"""

import math

import numpy as np

from packbed.kernels.jit import inlined, kernel

TWO_PI = 2.0 * math.pi

# Support-problem outcomes (number of load-carrying supports, or REST).
FREE_FALL = 0
ONE_SUPPORT = 1
TWO_SUPPORTS = 2
REST = 3

# A normal force (in units of the weight) at or below this carries no load: the contact is
# marginal and treated as released (see docs/model.md, "ties").
FORCE_TOL = 1e-10
# Separation rate (n . delta) below -SEPARATION_TOL means the motion would push into a contact.
SEPARATION_TOL = 1e-11
# Gram determinant below this: two normals are parallel, the pair cannot be a groove.
GRAM_TOL = 1e-14
# |delta| below this: gravity is balanced by the active supports (equilibrium); rounding
# leaves |delta| near 1e-12 at such points, so the margin is wide.
DELTA_TOL = 1e-9
# A normal within this (relative) of the plane through two others lies in it (the cone test of a
# statically indeterminate rest).
CONE_SIDE_TOL = 1e-12
# Contacts a moving sphere can hold at one point (a sphere on a square of four with a wall
# beside it has five; more means a degenerate input: the sphere stops with an error).
MAX_CONTACTS = 8


@kernel
def entering_root(D, A, B, s_max, h_tol, skip_below):
    """First s in [0, s_max] where h(s) = D + A cos s + B sin s falls through zero, else inf.

    A contact that is already closed to within h_tol and closing (h(0) <= h_tol, h'(0) < 0) is an
    event at s = 0. skip_below > 0 marks a support released at s = 0: while the new path leaves it
    or only grazes it (h'(0) >= -1000 h_tol, rounding of a tangent path), roots below skip_below
    are the release point itself and are ignored; a path that clearly closes on it again finds
    it like any other contact. Grazing drift stays far below the overlap tolerance.
    """
    closing = -1000.0 * h_tol > B if skip_below > 0.0 else B < 0.0
    if h_tol >= D + A and closing:
        return 0.0
    m2 = A * A + B * B
    if A > 0.0 and abs(D + A) <= h_tol:
        # Touching at s = 0 and curving in: the next zero of A (cos s - 1) + B sin s is
        # 2 atan2(B, A). The general formula loses it (D^2 against A^2 + B^2, and acos of a
        # value within rounding of 1, off by about 1e-7 rad): a grazing path would pass into
        # the contact.
        s = 2.0 * math.atan2(B, A)
    elif m2 <= D * D:
        return np.inf  # h never changes sign
    else:
        m = math.sqrt(m2)
        c = -D / m
        if c > 1.0:
            c = 1.0
        elif c < -1.0:
            c = -1.0
        s = math.atan2(B, A) + math.acos(c)
    if s < 0.0:
        s += TWO_PI
    elif s >= TWO_PI:
        s -= TWO_PI
    if s < skip_below and not closing:
        s += TWO_PI
    if s <= s_max:
        return s
    return np.inf


@kernel
def may_enter(D, A, B, cos_end, sin_end, h_tol):
    """False when h(s) = D + A cos s + B sin s stays above h_tol on [0, s_end], s_end <= pi.

    A cheap rejection before entering_root (no trigonometric call): over at most half a turn the
    slope of h changes sign at most once, so h can only reach zero at an end, or at an interior
    minimum of value D - |(A, B)|, which exists only if h falls at 0 and rises at s_end.
    """
    if h_tol >= D + A:
        return True
    if D + A * cos_end + B * sin_end <= h_tol:
        return True
    if B < 0.0 and B * cos_end - A * sin_end > 0.0:
        return D <= 0.0 or D * D <= A * A + B * B
    return False


@kernel
def lowest_point_angle(uz, vz):
    """Angle of the lowest point of the circle Q + rho (cos s u + sin s v), in (0, 2 pi)."""
    s = math.atan2(vz, uz) + math.pi
    if s >= TWO_PI:
        s -= TWO_PI
    if s <= 0.0:
        s += TWO_PI
    return s


@kernel
def solve3(ax, ay, az, bx, by, bz, cx, cy, cz):
    """Forces (ok, fa, fb, fc) with fa a + fb b + fc c = e_z, by Cramer's rule; ok False if the
    three normals are coplanar. Scalars in: see solve_supports."""
    det = ax * (by * cz - bz * cy) - bx * (ay * cz - az * cy) + cx * (ay * bz - az * by)
    ok = abs(det) >= GRAM_TOL
    d = det if ok else 1.0  # one way out (see packbed.kernels.jit); the forces unused if not ok
    # right-hand side (0, 0, 1): fa = (b x c)_z / det, fb = (c x a)_z / det, fc = (a x b)_z / det
    return ok, (bx * cy - by * cx) / d, (cx * ay - cy * ax) / d, (ax * by - ay * bx) / d


@inlined
def solve_rows(ax, ay, az, bx, by, bz, cx, cy, cz, ga, gb, gc):
    """(ok, x, y, z) with a . p = ga, b . p = gb, c . p = gc for the rows a, b, c, by Cramer's
    rule: p = (ga (b x c) + gb (c x a) + gc (a x b)) / det; ok False if they are coplanar."""
    bcx, bcy, bcz = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx
    cax, cay, caz = cy * az - cz * ay, cz * ax - cx * az, cx * ay - cy * ax
    abx, aby, abz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    det = ax * bcx + ay * bcy + az * bcz
    ok = abs(det) >= GRAM_TOL
    d = det if ok else 1.0  # one way out (see packbed.kernels.jit); p unused if not ok
    return (
        ok,
        (ga * bcx + gb * cax + gc * abx) / d,
        (ga * bcy + gb * cay + gc * aby) / d,
        (ga * bcz + gb * caz + gc * abz) / d,
    )


@kernel
def subset_bit(i, j):
    """Bit of a support subset of contacts (at most MAX_CONTACTS): {i} (j = -1) or the pair
    {i, j}, i < j (bits MAX_CONTACTS and up, in the order (0, 1), (0, 2), ..., (1, 2), ...)."""
    if j < 0:
        return 1 << i
    return 1 << (MAX_CONTACTS + i * (2 * MAX_CONTACTS - i - 1) // 2 + j - i - 1)


@inlined
def solve_supports(n, count, forbidden=0):
    """Which contacts carry the sphere, and where gravity then moves it.

    n[:count] are unit contact normals (support towards moving centre), count <= MAX_CONTACTS. The
    quasi-static motion is the projection of gravity (-e_z) onto the cone of directions that do
    not push into a contact: delta = -e_z + sum f_k n_k with f_k > 0 on the active set and
    n_k . delta >= 0 elsewhere. Returns (m, a0, a1, a2, f0, f1, f2, dx, dy, dz): m active
    contacts, the indices into n of the first two (-1 unused) or of the three a rest is recorded
    on, their forces and delta. m is REST when gravity is balanced with the sphere held: three
    supports with strictly positive forces, or (four or more contacts, statically indeterminate,
    e.g. a sphere on a square of four) e_z strictly inside the cone of all the normals, recorded
    on the three whose smallest force is largest (non-negative, by Caratheodory's theorem). m is
    -1 - m when no subset satisfies the conditions (numerically degenerate input), with the least
    violating one given. Scalars out: arrays crossing this per-event call would cost atomic
    reference counts. forbidden is a bit mask of subsets the caller found blocked (see
    subset_bit): they are not chosen.
    """
    # The first admissible subset is taken: a rest, then none, one, then two supports. The search
    # ends in one return (no early returns), and the loops over the contacts are written out here
    # rather than called: numba then prunes the reference count of n when it inlines this call
    # (a call that LLVM declines to inline keeps them; it did on AMD Zen 3: packbed.kernels.jit).
    found = False
    m, a0, a1, a2 = FREE_FALL, -1, -1, -1
    f0, f1, f2, dx, dy, dz = 0.0, 0.0, 0.0, 0.0, 0.0, -1.0
    # Rest on three supports: the triple whose smallest force is largest.
    best_min = -np.inf
    for i in range(count):
        for j in range(i + 1, count):
            for k in range(j + 1, count):
                ok, g0, g1, g2 = solve3(
                    n[i, 0], n[i, 1], n[i, 2], n[j, 0], n[j, 1], n[j, 2], n[k, 0], n[k, 1], n[k, 2]
                )
                smallest = min(g0, g1, g2)
                if ok and smallest > best_min:
                    best_min = smallest
                    a0, a1, a2, f0, f1, f2 = i, j, k, g0, g1, g2
    found = best_min > FORCE_TOL
    if not found and count >= 4 and best_min >= -FORCE_TOL:
        # Statically indeterminate: e_z strictly inside the cone of all the normals. The cone's
        # faces lie in the planes through pairs of normals that have every other normal on one
        # side; e_z must be strictly on the inner side of each, and there must be three or more.
        faces = 0
        inside = True
        for i in range(count):
            for j in range(i + 1, count):
                wx = n[i, 1] * n[j, 2] - n[i, 2] * n[j, 1]
                wy = n[i, 2] * n[j, 0] - n[i, 0] * n[j, 2]
                wz = n[i, 0] * n[j, 1] - n[i, 1] * n[j, 0]
                wn = math.sqrt(wx * wx + wy * wy + wz * wz)
                above = False
                below = False
                for k in range(count):
                    side = (n[k, 0] * wx + n[k, 1] * wy + n[k, 2] * wz) / max(wn, GRAM_TOL)
                    above = above or side > CONE_SIDE_TOL
                    below = below or side < -CONE_SIDE_TOL
                if wn > GRAM_TOL and above != below:
                    faces += 1
                    inward = wz / wn if above else -wz / wn
                    inside = inside and inward > FORCE_TOL
                elif wn > GRAM_TOL and not above:
                    inside = False  # every normal in one plane: the cone is flat
        found = inside and faces >= 3
    if found:
        m, dz = REST, 0.0
    else:
        a0, a1, a2, f0, f1, f2 = -1, -1, -1, 0.0, 0.0, 0.0
    best_violation = np.inf
    if not found:
        # Free fall: the smallest separation rate of gravity alone.
        for k in range(count):
            best_violation = min(best_violation, -n[k, 2])
        found = best_violation >= -SEPARATION_TOL
        if not found:
            m = -1 - FREE_FALL  # degenerate unless a subset below is admissible
    # One support: rolling on it.
    for i in range(count):
        fi = n[i, 2]
        if found or fi <= FORCE_TOL or forbidden & subset_bit(i, -1):
            continue
        ex = fi * n[i, 0]
        ey = fi * n[i, 1]
        ez = -1.0 + fi * n[i, 2]
        worst = np.inf
        for k in range(count):
            if k != i:
                worst = min(worst, n[k, 0] * ex + n[k, 1] * ey + n[k, 2] * ez)
        found = worst >= -SEPARATION_TOL
        if found or worst > best_violation:
            best_violation = worst
            m = ONE_SUPPORT if found else -1 - ONE_SUPPORT
            a0, a1, f0, f1, dx, dy, dz = i, -1, fi, 0.0, ex, ey, ez
    # Two supports: rolling in their groove.
    for i in range(count):
        for j in range(i + 1, count):
            if found or forbidden & subset_bit(i, j):
                continue
            c = n[i, 0] * n[j, 0] + n[i, 1] * n[j, 1] + n[i, 2] * n[j, 2]
            det = 1.0 - c * c
            if det < GRAM_TOL:
                continue
            fi = (n[i, 2] - c * n[j, 2]) / det
            fj = (n[j, 2] - c * n[i, 2]) / det
            # Any positive pair of forces will do here: rolling on i alone pushes into j at the
            # rate fj * det, so with 0 < fj <= FORCE_TOL and that rate beyond SEPARATION_TOL no
            # other subset is admissible, and only the groove lets the sphere move on.
            if fi <= 0.0 or fj <= 0.0:
                continue
            ex = fi * n[i, 0] + fj * n[j, 0]
            ey = fi * n[i, 1] + fj * n[j, 1]
            ez = -1.0 + fi * n[i, 2] + fj * n[j, 2]
            worst = np.inf
            for k in range(count):
                if k != i and k != j:
                    worst = min(worst, n[k, 0] * ex + n[k, 1] * ey + n[k, 2] * ez)
            found = worst >= -SEPARATION_TOL
            if found or worst > best_violation:
                best_violation = worst
                m = TWO_SUPPORTS if found else -1 - TWO_SUPPORTS
                a0, a1, f0, f1, dx, dy, dz = i, j, fi, fj, ex, ey, ez
    return m, a0, a1, a2, f0, f1, f2, dx, dy, dz
