"""Contact geometry of a vertical cylindrical tube (issue 14): the wall as a support and an event.

The tube has axis (ax, ay), radius rt and a flat floor z = 0. The centre of a sphere of radius r
inside it keeps to the circle of radius rw = rt - r about the axis: its gap to the wall is
g = rw - |p_xy - axis|, the wall's contact normal at the contact (from the wall to the centre)
points to the axis and depends on where the sphere touches. Not wired into the engine yet.

Along an arc p(s) = Q + rho (cos s u + sin s v) the squared axis distance is a trigonometric
polynomial of degree 2 in s, so the wall's first contact is the first root of a quartic in
tan(s / 2), solved on monotone pieces by packbed.kernels.flight's root finder (exact to the last
float, grazes and contacts at the start decided by their lowest non-zero term).

In the groove of a support sphere (centre c, contact distance rs = R + r) and the wall the centre
lies on the intersection of the sphere |p - c| = rs and the cylinder of radius rw about the
axis, parametrised by the azimuth phi about it: z(phi) = c_z + branch sqrt(rs^2 - d(phi)^2),
d the horizontal distance to c. The quasi-static forces of the groove (the two-contact case of
packbed.kernels.geometry.solve_supports, with the wall's n_z = 0) are f_s = n_s,z / (1 - k^2) and
f_w = -k n_s,z / (1 - k^2), k = n_s . n_w: only the upper branch (n_s,z > 0) carries the sphere.
Its first contact with another sphere along the path is found by conservative advancement (a
step never longer than the distance in which a proven lower bound of the gap can reach zero).
A sphere rests on the wall and two spheres when gravity lies inside the cone of the three
normals (wall_rest_forces), and on the wall and one sphere at the lowest point of their groove
(groove_rest: the wall's curvature holds it, which a first-order support problem cannot see).
"""

import math

import numpy as np

from packbed.kernels.flight import ZERO_TOL, first_entering_root
from packbed.kernels.geometry import FORCE_TOL, solve3
from packbed.kernels.jit import inlined

# How a groove path of the wall and one support sphere ends (groove_end).
GROOVE_LOWEST = 0  # the lowest point of the groove curve (a rest on two supports, groove_rest)
GROOVE_SUPPORT_RELEASE = 1  # the support's normal force falls to zero (the support's equator)
GROOVE_WALL_RELEASE = 2  # the wall's normal force falls to zero

# An azimuth within ANGLE_TOL (radians) of the top or the bottom of the groove curve is there.
ANGLE_TOL = 1e-12
# Sub-arcs of at most this angle keep tan(s / 2) of each within [0, 1] (a well-scaled quartic).
_SUB_ARC = 0.5 * math.pi
# Conservative-advancement steps of one groove path against one sphere before it gives up
# (groove_sphere_root then reports its last safe point as exhausted).
MAX_ADVANCE = 10_000


@inlined
def tube_gap(ax, ay, rt, px, py, r):
    """Distance between the surface of a sphere (radius r, centre p) and the tube wall."""
    return (rt - r) - math.sqrt((px - ax) ** 2 + (py - ay) ** 2)


@inlined
def tube_normal(ax, ay, px, py):
    """Unit contact normal of the wall at a sphere centred at p (from the wall to the centre:
    towards the axis, horizontal); (0, 0, 0) on the axis itself, where no sphere smaller than
    the tube touches the wall."""
    dx, dy = ax - px, ay - py
    d = math.sqrt(dx * dx + dy * dy)
    if d == 0.0:
        return 0.0, 0.0, 0.0
    return dx / d, dy / d, 0.0


@inlined
def inside_tube(ax, ay, rt, px, py, r, tol):
    """Whether a sphere lies inside the wall to within tol (a gap of at least -tol)."""
    return tube_gap(ax, ay, rt, px, py, r) >= -tol


@inlined
def tube_entry_point(rng, ax, ay, rt, r):
    """Uniformly random (x, y) of an entering centre over the disc of radius rt - r (uniform in
    area: the radius is the square root of a uniform number; two draws, radius first)."""
    rad = (rt - r) * math.sqrt(rng.random())
    phi = 2.0 * math.pi * rng.random()
    return ax + rad * math.cos(phi), ay + rad * math.sin(phi)


@inlined
def tube_arc_coefficients(ax, ay, rw, qx, qy, rho, ux, uy, vx, vy):
    """(a0, a1, b1, a2, b2) of F(s) = |p_xy(s) - axis|^2 - rw^2 = a0 + a1 cos s + b1 sin s
    + a2 cos 2s + b2 sin 2s along the arc p(s) = Q + rho (cos s u + sin s v) (F > 0: overlap)."""
    dx, dy = qx - ax, qy - ay
    uu = ux * ux + uy * uy
    vv = vx * vx + vy * vy
    a0 = dx * dx + dy * dy + 0.5 * rho * rho * (uu + vv) - rw * rw
    a1 = 2.0 * rho * (dx * ux + dy * uy)
    b1 = 2.0 * rho * (dx * vx + dy * vy)
    a2 = 0.5 * rho * rho * (uu - vv)
    b2 = rho * rho * (ux * vx + uy * vy)
    return a0, a1, b1, a2, b2


@inlined
def _half_angle_quartic(a0, a1, b1, a2, b2):
    """(c4, c3, c2, c1, c0) of (1 + t^2)^2 F(s), t = tan(s / 2), F as in tube_arc_coefficients."""
    return (a0 - a1 + a2, 2.0 * b1 - 4.0 * b2, 2.0 * a0 - 6.0 * a2, 2.0 * b1 + 4.0 * b2,
            a0 + a1 + a2)


@inlined
def _arc_gap_at(ax, ay, rw, qx, qy, rho, ux, uy, vx, vy, s):
    """The wall gap rw - |p_xy(s) - axis| at s on the arc."""
    c, sn = math.cos(s), math.sin(s)
    return rw - math.sqrt((qx - ax + rho * (c * ux + sn * vx)) ** 2
                          + (qy - ay + rho * (c * uy + sn * vy)) ** 2)


@inlined
def _arc_search(ax, ay, rw, qx, qy, rho, ux, uy, vx, vy, s_from, s_to, h_tol, speed):
    """First s in [s_from, s_to] where the wall gap falls to zero (see tube_arc_root), or inf.

    The arc is cut into sub-arcs of at most a quarter turn. One whose end gaps g_a, g_b exceed
    what the gap can lose over it, g_a + g_b > speed * length + 2 h_tol (speed: the largest
    horizontal speed, so the gap is speed-Lipschitz), stays above h_tol and is skipped. On the
    others the gap times 2 rw (1 + t^2)^2 is a quartic in t = tan((s - s_start) / 2), t in
    [0, 1], whose first entering root comes from flight.first_entering_root (touch tolerance
    2 rw h_tol: a gap tolerance between h_tol / 4 and h_tol).
    """
    f_scale = 2.0 * rw * h_tol / ZERO_TOL
    n_sub = max(1, math.ceil((s_to - s_from) / _SUB_ARC))
    length = (s_to - s_from) / n_sub
    t_max = math.tan(0.5 * length)
    found = np.inf
    g_b = _arc_gap_at(ax, ay, rw, qx, qy, rho, ux, uy, vx, vy, s_from)
    for k in range(n_sub):
        if found < np.inf:
            break
        alpha = s_from + k * length
        g_a = g_b
        g_b = _arc_gap_at(ax, ay, rw, qx, qy, rho, ux, uy, vx, vy, alpha + length)
        if g_a > h_tol and g_a + g_b > speed * length + 2.0 * h_tol:
            continue
        ca, sa = math.cos(alpha), math.sin(alpha)
        # The same arc started at alpha: u' = cos(alpha) u + sin(alpha) v, v' = u' rotated on.
        a0, a1, b1, a2, b2 = tube_arc_coefficients(
            ax, ay, rw, qx, qy, rho, ca * ux + sa * vx, ca * uy + sa * vy,
            ca * vx - sa * ux, ca * vy - sa * uy
        )
        c4, c3, c2, c1, c0 = _half_angle_quartic(a0, a1, b1, a2, b2)
        t = first_entering_root(-c4, -c3, -c2, -c1, -c0, t_max, f_scale, 1.0)
        if t < np.inf:
            found = min(alpha + 2.0 * math.atan(t), s_to)
    return found


@inlined
def tube_arc_root(ax, ay, rw, qx, qy, rho, ux, uy, vx, vy, s_lo, s_hi, h_tol, skip_below):
    """First s in [s_lo, s_hi] where the wall gap g(s) = rw - |p_xy(s) - axis| falls through
    zero along the arc p(s) = Q + rho (cos s u + sin s v), rw = rt - r; inf if none.

    As geometry.entering_root for a planar wall: an arc that starts touching (g within h_tol)
    and closing is an event at s_lo, one that starts touching and leaves is searched past s_lo;
    a graze (a local minimum of g within h_tol) is a touch at that minimum, never stepped over.
    skip_below > 0 marks the wall as released at s_lo: while the arc leaves it or only grazes it
    (g'(s_lo) >= -1000 h_tol) roots below s_lo + skip_below are the release point itself.
    """
    # Rejection without a trigonometric call: the horizontal projection of the circle is an
    # ellipse of semi-major axis rho sqrt(lambda_max) about Q_xy; if it stays inside rw - h_tol
    # the gap never falls to h_tol.
    pp = ux * ux + uy * uy
    qq = vx * vx + vy * vy
    pq = ux * vx + uy * vy
    lam = 0.5 * (pp + qq) + math.sqrt(0.25 * (pp - qq) ** 2 + pq * pq)
    speed = rho * math.sqrt(lam)
    if math.sqrt((qx - ax) ** 2 + (qy - ay) ** 2) + speed < rw - h_tol:
        return np.inf
    # A second search from s_lo + skip_below when the first found the release point itself (one
    # call site of _arc_search: numba inlines it, and its root finder, once).
    s = np.inf
    s_from = s_lo
    for attempt in range(2):
        if attempt == 0 or s_from > s_lo:
            s = _arc_search(ax, ay, rw, qx, qy, rho, ux, uy, vx, vy, s_from, s_hi, h_tol, speed)
        if attempt == 0 and skip_below > 0.0 and s < s_lo + skip_below:
            c, sn = math.cos(s_lo), math.sin(s_lo)
            x = qx - ax + rho * (c * ux + sn * vx)
            y = qy - ay + rho * (c * uy + sn * vy)
            dx = rho * (c * vx - sn * ux)
            dy = rho * (c * vy - sn * uy)
            rate = -(x * dx + y * dy) / max(math.sqrt(x * x + y * y), 1e-300)  # g'(s_lo)
            if rate >= -1000.0 * h_tol and s_lo + skip_below < s_hi:
                s_from = s_lo + skip_below
            elif rate >= -1000.0 * h_tol:
                s = np.inf
    return s


@inlined
def _support_offset(ax, ay, cx, cy):
    """(ex, ey, rho_c): the support's horizontal offset from the tube axis and its length."""
    ex, ey = cx - ax, cy - ay
    return ex, ey, math.sqrt(ex * ex + ey * ey)


@inlined
def groove_point(ax, ay, rw, cx, cy, cz, rs, branch, phi):
    """Centre (x, y, z, exists) at azimuth phi on the groove of the wall and the support sphere
    c (contact distance rs); branch +1 above the support's equator, -1 below. exists is False
    where the horizontal distance to c exceeds rs (z is then c_z)."""
    x = ax + rw * math.cos(phi)
    y = ay + rw * math.sin(phi)
    w2 = rs * rs - (x - cx) ** 2 - (y - cy) ** 2
    return x, y, cz + branch * math.sqrt(max(w2, 0.0)), w2 >= 0.0


@inlined
def groove_forces(ax, ay, rw, cx, cy, cz, rs, branch, phi):
    """Normal forces (f_s, f_w), in units of the weight, of the support and the wall that hold
    a sphere at azimuth phi in their groove while it moves along it quasi-statically: the
    two-support case of solve_supports, -e_z + f_s n_s + f_w n_w orthogonal to both normals."""
    x, y, z, _ = groove_point(ax, ay, rw, cx, cy, cz, rs, branch, phi)
    nsx, nsy, nsz = (x - cx) / rs, (y - cy) / rs, (z - cz) / rs
    nwx, nwy, _ = tube_normal(ax, ay, x, y)
    k = nsx * nwx + nsy * nwy
    det = max(1.0 - k * k, 1e-300)
    return nsz / det, -k * nsz / det


@inlined
def groove_downhill(ax, ay, rw, cx, cy, cz, rs, branch, phi):
    """The sense (+1: increasing phi, -1: decreasing, 0: at the top or bottom of the curve, or
    level everywhere when the support is on the axis) in which gravity moves the sphere.

    z'(phi) = -branch rw rho_c sin(phi - phi_c) / sqrt(rs^2 - d^2), phi_c the support's azimuth.
    """
    ex, ey, rho_c = _support_offset(ax, ay, cx, cy)
    s = math.sin(phi) * ex - math.cos(phi) * ey  # rho_c sin(phi - phi_c)
    if abs(s) <= ANGLE_TOL * rho_c or rho_c == 0.0:
        return 0
    return 1 if branch * s > 0.0 else -1


@inlined
def _psi(ax, ay, cx, cy, phi):
    """The azimuth phi - phi_c relative to the support's, in (-pi, pi] (0 for a support on the
    axis)."""
    ex, ey, _ = _support_offset(ax, ay, cx, cy)
    return math.atan2(math.sin(phi) * ex - math.cos(phi) * ey,
                      math.cos(phi) * ex + math.sin(phi) * ey)


@inlined
def groove_end(ax, ay, rw, cx, cy, cz, rs, branch, phi0, tie_sense):
    """(phi_end, kind) where the downhill groove path from phi0 ends: GROOVE_LOWEST (the lowest
    point, psi = phi - phi_c = +-pi on the upper branch), GROOVE_SUPPORT_RELEASE (the support's
    equator, where f_s = n_s,z / (1 - k^2) falls to zero) or GROOVE_WALL_RELEASE; phi_end = phi0
    when the support's force is already at most FORCE_TOL there, or the wall's below -FORCE_TOL
    (at most FORCE_TOL on the top of the curve). tie_sense (+-1) is the sense taken from the
    top of the curve (psi = 0), where gravity does not choose one.

    Along the downhill path of the upper branch |psi| grows, so f_w, of the sign of
    rw - rho_c cos(psi), only grows: the wall is never released on the way, only at the start.
    """
    f_s, f_w = groove_forces(ax, ay, rw, cx, cy, cz, rs, branch, phi0)
    sense = groove_downhill(ax, ay, rw, cx, cy, cz, rs, branch, phi0)
    _, _, rho_c = _support_offset(ax, ay, cx, cy)
    psi0 = abs(_psi(ax, ay, cx, cy, phi0))
    phi_end, kind = phi0, GROOVE_LOWEST
    if f_s <= FORCE_TOL:
        kind = GROOVE_SUPPORT_RELEASE
    elif f_w < -FORCE_TOL or (f_w <= FORCE_TOL and sense == 0):
        # A wall whose force is zero within FORCE_TOL is left only from the top of the curve
        # (the apex of a support touching the wall, which a sphere on it touches too: the tie
        # rule takes it away from the wall). Just off the top the wall holds it along the path,
        # where that force grows; left there, the arc on the support alone curves back into
        # the wall, is blocked, and no motion is left (a D/d = 20 tube, 1 packing in 100).
        kind = GROOVE_WALL_RELEASE
    elif rho_c > 0.0 and (sense != 0 or psi0 < 0.5 * math.pi):
        if sense == 0:
            sense = tie_sense
        # The branch point d = rs (z = c_z): cos(psi_b) = (rw^2 + rho_c^2 - rs^2) / (2 rw rho_c).
        cos_b = (rw * rw + rho_c * rho_c - rs * rs) / (2.0 * rw * rho_c)
        psi_end = math.pi
        if cos_b >= -1.0:
            psi_end = math.acos(min(cos_b, 1.0))
            kind = GROOVE_SUPPORT_RELEASE
        phi_end = phi0 + sense * max(psi_end - psi0, 0.0)
    return phi_end, kind


@inlined
def groove_rest(ax, ay, rw, cx, cy, cz, rs, phi):
    """(rests, f_s, f_w): whether a sphere at azimuth phi on the upper branch of the groove is
    at rest on the wall and the support alone: both forces above FORCE_TOL at the lowest point of
    the curve (psi = +-pi), or anywhere on a level curve (the support on the axis: neutral).

    The two normals leave the curve's tangent free to first order; the wall's curvature makes
    z(phi) rise on both sides of that lowest point, so the sphere is held there. solve_supports
    (first order) sees gravity balanced by two supports there and cannot tell it from a top.
    """
    f_s, f_w = groove_forces(ax, ay, rw, cx, cy, cz, rs, 1.0, phi)
    _, _, rho_c = _support_offset(ax, ay, cx, cy)
    lowest = rho_c == 0.0 or math.pi - abs(_psi(ax, ay, cx, cy, phi)) <= ANGLE_TOL
    return f_s > FORCE_TOL and f_w > FORCE_TOL and lowest, f_s, f_w


@inlined
def wall_rest_forces(ax, ay, px, py, pz, c1x, c1y, c1z, c2x, c2y, c2z):
    """(rests, f_w, f_1, f_2): a sphere centred at p held by the wall and two support spheres
    (centres c1, c2, touching): the forces of e_z = f_w n_w + f_1 n_1 + f_2 n_2 (Cramer's rule,
    geometry.solve3) with the wall's normal taken at p, and whether all three exceed FORCE_TOL
    (gravity strictly inside the cone of the three normals: a stable rest, to first order)."""
    nwx, nwy, nwz = tube_normal(ax, ay, px, py)
    d1 = math.sqrt((px - c1x) ** 2 + (py - c1y) ** 2 + (pz - c1z) ** 2)
    d2 = math.sqrt((px - c2x) ** 2 + (py - c2y) ** 2 + (pz - c2z) ** 2)
    ok, f_w, f_1, f_2 = solve3(
        nwx, nwy, nwz, (px - c1x) / d1, (py - c1y) / d1, (pz - c1z) / d1,
        (px - c2x) / d2, (py - c2y) / d2, (pz - c2z) / d2
    )
    return ok and min(f_w, f_1, f_2) > FORCE_TOL, f_w, f_1, f_2


@inlined
def groove_floor_root(ax, ay, rw, cx, cy, cz, rs, branch, r, phi0, phi1):
    """First phi from phi0 towards phi1 (a downhill path: z monotone) where the sphere reaches
    the floor (z = r), phi0 if it starts there, inf if it does not reach it; closed form."""
    _, _, z0, _ = groove_point(ax, ay, rw, cx, cy, cz, rs, branch, phi0)
    _, _, z1, _ = groove_point(ax, ay, rw, cx, cy, cz, rs, branch, phi1)
    _, _, rho_c = _support_offset(ax, ay, cx, cy)
    result = np.inf
    if z0 <= r:
        result = phi0
    elif z1 <= r and rho_c > 0.0:
        # d^2 = rs^2 - (r - c_z)^2 = rw^2 + rho_c^2 - 2 rw rho_c cos(psi)
        d2 = rs * rs - (r - cz) ** 2
        cos_f = (rw * rw + rho_c * rho_c - d2) / (2.0 * rw * rho_c)
        psi_f = math.acos(min(max(cos_f, -1.0), 1.0))
        psi0 = abs(_psi(ax, ay, cx, cy, phi0))
        sense = 1.0 if phi1 > phi0 else -1.0
        step = abs(psi_f - psi0)
        result = phi0 + sense * min(step, abs(phi1 - phi0))
    return result


@inlined
def _groove_gap(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, rr, phi):
    """(gap, x, y, z): the centre at azimuth phi on the groove and its gap to sphere b
    (contact distance rr)."""
    x, y, z, _ = groove_point(ax, ay, rw, cx, cy, cz, rs, branch, phi)
    return math.sqrt((x - bx) ** 2 + (y - by) ** 2 + (z - bz) ** 2) - rr, x, y, z


@inlined
def _groove_slope(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, phi, sense):
    """(slope, speed): the rate of change of the distance to b per unit path length at phi,
    moving in sense (+-1), and the path length per radian of phi there (inf at the branch
    point, where the curve is vertical)."""
    x, y, z, _ = groove_point(ax, ay, rw, cx, cy, cz, rs, branch, phi)
    ex, ey, _ = _support_offset(ax, ay, cx, cy)
    w = abs(z - cz)
    # dp/dphi times w (finite at the branch point, where w = 0 and the tangent is vertical).
    tx = -rw * math.sin(phi) * w
    ty = rw * math.cos(phi) * w
    tz = -branch * rw * (math.sin(phi) * ex - math.cos(phi) * ey)
    tn = math.sqrt(tx * tx + ty * ty + tz * tz)
    dx, dy, dz = x - bx, y - by, z - bz
    dn = math.sqrt(dx * dx + dy * dy + dz * dz)
    speed = tn / w if w > 0.0 else np.inf
    return sense * (dx * tx + dy * ty + dz * tz) / max(tn * dn, 1e-300), speed


@inlined
def _safe_length(h, slope, curv):
    """Path length over which a gap h > 0 with this slope and |h''| <= curv stays positive: the
    first zero of h + slope l - curv l^2 / 2."""
    return 2.0 * h / (math.sqrt(slope * slope + 2.0 * curv * h) - slope)


@inlined
def _length_bound(rw, dphi, xa, ya, za, xb, yb, zb, kappa):
    """An upper bound of the path length between two points of the groove curve dphi apart.

    rw |dphi| + |dz| always bounds it (z monotone). When that is at most pi / kappa, Schur's
    comparison theorem (a curve of curvature <= kappa is no shorter in chord than the circle
    arc of curvature kappa of the same length) gives (2 / kappa) asin(kappa chord / 2), which
    is within (kappa chord)^2 / 24 of the chord: tight for the short steps near a contact.
    """
    rough = rw * abs(dphi) + abs(zb - za)
    chord = math.sqrt((xb - xa) ** 2 + (yb - ya) ** 2 + (zb - za) ** 2)
    half = 0.5 * kappa * chord
    bound = rough
    if kappa * rough <= math.pi and half < 1.0:
        bound = min(rough, math.asin(half) / (0.5 * kappa))
    return bound


@inlined
def groove_sphere_root(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, rr, phi0, phi1, h_tol,
                       skip_below):
    """(phi, exhausted): first azimuth from phi0 towards phi1 where the sphere moving in the
    groove of the wall and support c touches sphere b (contact distance rr), inf if none.

    The path from phi0 to phi1 must be downhill (z monotone: groove_end's). The returned point
    has a gap in (-rounding, h_tol], or above h_tol by at most the move of one float step of phi
    (near a support's equator, where the curve turns vertical): the gap is never stepped over.
    Each step is proven free of contact: along the path (arc length l) the gap h is 1-Lipschitz
    and |h''| <= M = 1 / rr + kappa, with the curve's curvature kappa <= (1 / rs + 1 / rw) /
    sin(gamma) (gamma the angle between the two surface normals, smallest at an end of the
    path), so h stays positive for l < 2 h / (sqrt(h'^2 + 2 M h) - h'); a step's length is
    bounded by _length_bound. A step twice the last is taken when the bounds from its two ends
    cover it. Converges quadratically to a crossing. Touching b at phi0: closing (h' < 0, or
    below -1000 h_tol when skip_below > 0 marks b released) is a contact at phi0, otherwise the
    search starts skip_below (at least ANGLE_TOL) further on. exhausted is True if MAX_ADVANCE
    steps did not settle it (phi is then the last safe point).
    """
    sense = 1.0 if phi1 >= phi0 else -1.0
    _, _, rho_c = _support_offset(ax, ay, cx, cy)
    k0 = -(rw - rho_c * math.cos(_psi(ax, ay, cx, cy, phi0))) / rs
    k1 = -(rw - rho_c * math.cos(_psi(ax, ay, cx, cy, phi1))) / rs
    sin_gamma = math.sqrt(max(1.0 - max(k0 * k0, k1 * k1), 0.0))
    kappa = (1.0 / rs + 1.0 / rw) / max(sin_gamma, 1e-12)
    curv = 1.0 / rr + kappa
    a = phi0
    ha, xa, ya, za = _groove_gap(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, rr, a)
    last = 0.0
    result = np.inf
    exhausted = False
    done = False
    if ha <= h_tol:
        slope, _ = _groove_slope(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, a, sense)
        closing = slope < -1000.0 * h_tol if skip_below > 0.0 else slope < 0.0
        if closing:
            result, done = phi0, True
        else:
            a = phi0 + sense * min(max(skip_below, ANGLE_TOL), abs(phi1 - phi0))
            ha, xa, ya, za = _groove_gap(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, rr, a)
            if ha <= 0.0:
                result, done = phi0, True  # back in contact within the skip: touching still
    hb, xb, yb, zb = _groove_gap(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, rr, phi1)
    if not done and ha + hb > rw * abs(phi1 - a) + abs(zb - za):
        done = True  # the whole path is too short to reach b (1-Lipschitz gap)
    for _ in range(MAX_ADVANCE):
        if done:
            break
        if ha <= h_tol:
            result, done = a, True
            continue
        if a == phi1:
            done = True
            continue
        slope, speed = _groove_slope(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, a, sense)
        safe = _safe_length(ha, slope, curv)
        # Twice the last step is taken when the bounds from its two ends cover it (a root
        # inside would lie beyond both), else the step proven from a alone.
        dphi = min(2.0 * last, abs(phi1 - a))
        accepted = False
        if dphi * speed > safe:
            b = a + sense * dphi
            hb, xb, yb, zb = _groove_gap(ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, rr, b)
            if hb > h_tol:
                slope_b, _ = _groove_slope(
                    ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, b, -sense
                )
                length = _length_bound(rw, dphi, xa, ya, za, xb, yb, zb, kappa)
                accepted = length <= safe + _safe_length(hb, slope_b, curv)
        if not accepted:
            dphi = min(safe / max(speed, rw), abs(phi1 - a))
            # Shrink until the step's length bound is within the safe length.
            for _ in range(64):
                b = a + sense * dphi
                hb, xb, yb, zb = _groove_gap(
                    ax, ay, rw, cx, cy, cz, rs, branch, bx, by, bz, rr, b
                )
                length = _length_bound(rw, dphi, xa, ya, za, xb, yb, zb, kappa)
                if length <= safe:
                    break
                dphi *= 0.9 * safe / length
            if length > safe:
                result, exhausted, done = a, True, True  # not proven safe: stop at a
                continue
        last = dphi
        if b == a:
            result, done = a, True  # no float left before the contact
            continue
        a, ha, xa, ya, za = b, hb, xb, yb, zb
    if not done:
        result, exhausted = a, True
    return result, exhausted
