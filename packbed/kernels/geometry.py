"""Analytic geometry of the deposition motion: sinusoid roots and the support (force) problem.

Every path of a moving sphere is a vertical segment or an arc of a circle
p(s) = Q + rho (cos s u + sin s v). Along an arc, the gap to a sphere, a wall or the floor, and the
normal force on a support are all of the form h(s) = D + A cos s + B sin s, so each event is the
first root of such a sinusoid, found in closed form (no time stepping).
"""

import math

import numpy as np
from numba import njit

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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def lowest_point_angle(uz, vz):
    """Angle of the lowest point of the circle Q + rho (cos s u + sin s v), in (0, 2 pi)."""
    s = math.atan2(vz, uz) + math.pi
    if s >= TWO_PI:
        s -= TWO_PI
    if s <= 0.0:
        s += TWO_PI
    return s


@njit(cache=True, error_model="numpy")
def _solve3(n):
    """Forces (f0, f1, f2) with f0 n0 + f1 n1 + f2 n2 = e_z, by Cramer's rule; ok False if the
    three normals are coplanar."""
    a00, a10, a20 = n[0, 0], n[0, 1], n[0, 2]
    a01, a11, a21 = n[1, 0], n[1, 1], n[1, 2]
    a02, a12, a22 = n[2, 0], n[2, 1], n[2, 2]
    det = (
        a00 * (a11 * a22 - a12 * a21)
        - a01 * (a10 * a22 - a12 * a20)
        + a02 * (a10 * a21 - a11 * a20)
    )
    if abs(det) < GRAM_TOL:
        return False, 0.0, 0.0, 0.0
    # right-hand side (0, 0, 1)
    return (
        True,
        (a01 * a12 - a02 * a11) / det,
        -(a00 * a12 - a02 * a10) / det,
        (a00 * a11 - a01 * a10) / det,
    )


@njit(cache=True, error_model="numpy")
def _min_separation(n, count, skip_a, skip_b, dx, dy, dz):
    """Smallest n_k . delta over the contacts other than skip_a and skip_b (inf if none)."""
    worst = np.inf
    for k in range(count):
        if k != skip_a and k != skip_b:
            rate = n[k, 0] * dx + n[k, 1] * dy + n[k, 2] * dz
            worst = min(worst, rate)
    return worst


@njit(cache=True, error_model="numpy")
def subset_bit(i, j):
    """Bit of a support subset of up to three contacts: {i} (j = -1) or the pair {i, j}, i < j."""
    if j < 0:
        return 1 << i
    return 1 << (2 + i + j)  # pairs (0, 1), (0, 2), (1, 2): bits 3, 4, 5


@njit(cache=True, error_model="numpy", inline="always")
def solve_supports(n, count, forbidden=0):
    """Which contacts carry the sphere, and where gravity then moves it.

    n[:count] are unit contact normals (support towards moving centre). The quasi-static motion is
    the projection of gravity (-e_z) onto the cone of directions that do not push into a contact:
    delta = -e_z + sum f_k n_k with f_k > 0 on the active set and n_k . delta >= 0 elsewhere.
    Returns (m, a0, a1, f0, f1, f2, dx, dy, dz): m active contacts, the indices into n of the first
    two (-1 unused; a rest uses 0, 1, 2), their forces and delta. m is REST when three supports
    hold the sphere with strictly positive forces, and -1 - m when no subset satisfies the
    conditions (numerically degenerate input), with the least violating one given. Scalars out:
    arrays crossing this per-event call would cost atomic reference counts. forbidden is a bit
    mask of subsets the caller found blocked (see subset_bit): they are not chosen.
    """
    # The first admissible subset is taken: three supports (a stable rest when e_z lies strictly
    # inside the cone of the normals), none, one, then two. The search ends in one return (no
    # early returns): numba then prunes the reference count of n when it inlines this call.
    found = False
    m, a0, a1, f0, f1, f2, dx, dy, dz = FREE_FALL, -1, -1, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0
    if count == 3:
        ok, g0, g1, g2 = _solve3(n)
        if ok and g0 > FORCE_TOL and g1 > FORCE_TOL and g2 > FORCE_TOL:
            found = True
            m, a0, a1, f0, f1, f2, dz = REST, 0, 1, g0, g1, g2, 0.0
    best_violation = np.inf
    if not found:
        best_violation = _min_separation(n, count, -1, -1, 0.0, 0.0, -1.0)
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
        worst = _min_separation(n, count, i, -1, ex, ey, ez)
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
            worst = _min_separation(n, count, i, j, ex, ey, ez)
            found = worst >= -SEPARATION_TOL
            if found or worst > best_violation:
                best_violation = worst
                m = TWO_SUPPORTS if found else -1 - TWO_SUPPORTS
                a0, a1, f0, f1, dx, dy, dz = i, j, fi, fj, ex, ey, ez
    return m, a0, a1, f0, f1, f2, dx, dy, dz
