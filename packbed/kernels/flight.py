"""Free flight under gravity (and optional Stokes drag): exact first-contact times.

Without drag a sphere flies on the parabola p(t) = p0 + v0 t - g t^2 / 2 e_z. Its gap to a fixed
sphere, |p(t) - c|^2 - rr^2 (rr the contact distance), is a quartic in t; its gap to a plane or
the floor is a quadratic. The first contact is the first point where that polynomial falls to
zero. It is found without stepping in time: the polynomial's critical points (roots of its
derivative, found the same way one degree lower, down to a quadratic in closed form) split
[0, t_max] into monotone pieces, the first piece that falls to zero holds the root, and a
safeguarded Newton-bisection polishes it to the last float before contact. A grazing tangency is
a local minimum at or below the touch tolerance: it is a contact at that minimum, never stepped
over. A sphere that starts in contact has the polynomial's constant term (and any coefficient
within rounding of zero) set to zero, so its leading low-order term decides at once whether it
closes (an event at t = 0) or separates (the root at t = 0 is factored out). A contact the
caller has *released* (its support problem found it neither closing at first order nor at
second: inertial.carrying_supports, with that problem's tolerances) is not judged again here at
those orders: its constant, rate and curvature terms are taken as zero where they are not
positive, so the flight and the support problem cannot disagree about a normal acceleration
within the support problem's tolerance of zero (they did: a sphere leaving a support at
w = -2e-11 g, which the support problem let fly, had its flight close at t = 0, again and again,
until its event budget ran out). Only the third-order term can still close a released contact
at t = 0.

With linear drag of relaxation time tau the flight is exponential in t (drag_state); the gap to a
plane has at most one critical point (closed form), and the gap to a sphere is found by
conservative advancement: a step never longer than the time in which a lower bound of the gap
(its value, rate and a bound on its curvature) can reach zero, so no contact is stepped over.
"""

import math

import numpy as np

from packbed.kernels.jit import inlined, kernel

# A polynomial coefficient c_k below ZERO_TOL * f_scale / t_scale^k counts as zero (rounding of a
# contact at t = 0), with f_scale the unit of the gap function and t_scale its time unit.
ZERO_TOL = 1e-12
# Newton-bisection iterations to polish a root (each halves the bracket at worst).
MAX_POLISH = 200
# Conservative-advancement steps of one drag flight against one sphere before it gives up (a
# contact is then reported at the last safe point, t = -1 flags it: never met in the tests).
MAX_ADVANCE = 100_000


@inlined
def _poly(c4, c3, c2, c1, c0, t):
    """Value and derivative of c4 t^4 + c3 t^3 + c2 t^2 + c1 t + c0."""
    p = (((c4 * t + c3) * t + c2) * t + c1) * t + c0
    dp = ((4.0 * c4 * t + 3.0 * c3) * t + 2.0 * c2) * t + c1
    return p, dp


@inlined
def quadratic_roots(a, b, c):
    """Real roots (n, x1, x2), x1 <= x2, of a x^2 + b x + c (a may be zero; n = 0, 1 or 2).

    The stable form q = -(b + sign(b) sqrt(disc)) / 2, x = q / a and c / q avoids cancellation.
    """
    if a == 0.0:
        if b == 0.0:
            return 0, 0.0, 0.0
        x = -c / b
        return 1, x, x
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return 0, 0.0, 0.0
    sq = math.sqrt(disc)
    q = -0.5 * (b + sq) if b >= 0.0 else -0.5 * (b - sq)
    if q == 0.0:
        return 2, 0.0, 0.0
    x1 = q / a
    x2 = c / q
    if x1 > x2:
        x1, x2 = x2, x1
    return 2, x1, x2


@inlined
def polish_root(c4, c3, c2, c1, c0, lo, hi):
    """Root of the polynomial in [lo, hi], given p(lo) > 0 >= p(hi) or p(lo) < 0 <= p(hi).

    Safeguarded Newton (a bisection whenever Newton leaves the bracket or stalls), then the last
    float on lo's side: the returned t has the sign of p(lo) (or p(t) = 0), so a gap polished
    this way is never negative.
    """
    p_lo, _ = _poly(c4, c3, c2, c1, c0, lo)
    lo_positive = p_lo > 0.0
    t = 0.5 * (lo + hi)
    width = hi - lo
    for _ in range(MAX_POLISH):
        p, dp = _poly(c4, c3, c2, c1, c0, t)
        if p == 0.0:
            return t
        if (p > 0.0) == lo_positive:
            lo = t
        else:
            hi = t
        step_ok = dp != 0.0
        t_new = t - p / dp if step_ok else t
        if not step_ok or t_new <= lo or t_new >= hi or abs(t_new - t) > 0.5 * width:
            t_new = 0.5 * (lo + hi)
        width = abs(t_new - t)
        if t_new == t or hi - lo <= 4e-16 * max(abs(lo), abs(hi)) or width == 0.0:
            break
        t = t_new
    # Newton may have converged from hi's side: step back float by float to lo's sign.
    t = min(max(t, lo), hi)
    for _ in range(64):
        p, _ = _poly(c4, c3, c2, c1, c0, t)
        if p == 0.0 or (p > 0.0) == lo_positive:
            return t
        t = np.nextafter(t, lo)
    return lo


@inlined
def _cubic_roots_in(d3, d2, d1, d0, lo, hi):
    """Simple real roots (n, x1, x2, x3) of d3 t^3 + d2 t^2 + d1 t + d0 strictly inside (lo, hi),
    ascending: the critical points (a quadratic) split it into monotone pieces, each sign change
    is polished. A double root (a touch without crossing) is not a sign change: it is left out,
    which is harmless for its use here (it does not change the monotonicity of the quartic)."""
    n_c, e1, e2 = quadratic_roots(3.0 * d3, 2.0 * d2, d1)
    # The critical points inside (lo, hi), ascending (hi for none).
    b1, b2 = hi, hi
    if n_c >= 1 and lo < e1 < hi:
        b1 = e1
    if n_c == 2 and lo < e2 < hi and e2 > e1:
        if b1 == hi:
            b1 = e2
        else:
            b2 = e2
    n = 0
    x1, x2, x3 = hi, hi, hi
    a = lo
    pa, _ = _poly(0.0, d3, d2, d1, d0, a)
    for k in range(3):
        b = b1 if k == 0 else (b2 if k == 1 else hi)
        if b <= a:
            continue
        pb, _ = _poly(0.0, d3, d2, d1, d0, b)
        if (pa > 0.0 and pb <= 0.0) or (pa < 0.0 and pb >= 0.0):
            x = polish_root(0.0, d3, d2, d1, d0, a, b)
            if lo < x < hi:
                if n == 0:
                    x1 = x
                elif n == 1:
                    x2 = x
                else:
                    x3 = x
                n += 1
        a, pa = b, pb
    return n, x1, x2, x3


@inlined
def _first_root(c4, c3, c2, c1, c0, t_max, f_scale, t_scale, released):
    """first_entering_root, and for a released contact (released True) its first root after
    leaving: constant, rate and curvature terms that are not positive beyond rounding are zero
    (the caller's support problem has found it not closing at those orders), so only a negative
    third-order term closes it at t = 0."""
    tol0 = ZERO_TOL * f_scale
    if released or c0 <= tol0:
        # In contact: zero every coefficient within rounding of zero, from the lowest up; the
        # first one that is not zero decides.
        c0 = 0.0
        tol = tol0 / t_scale
        if c1 < -tol and not released:
            return 0.0
        if c1 <= tol:
            c1 = 0.0
            tol /= t_scale
            if c2 < -tol and not released:
                return 0.0
            if c2 <= tol:
                c2 = 0.0
                tol /= t_scale
                if c3 < -tol:
                    return 0.0
                if c3 <= tol:
                    c3 = 0.0
                    if c4 <= 0.0:
                        return 0.0 if c4 < 0.0 else np.inf
    if t_max == np.inf:
        # Past the Cauchy bound 1 + max |c_k / c_lead| of the roots the sign no longer changes.
        lead = c4 if c4 != 0.0 else (c3 if c3 != 0.0 else (c2 if c2 != 0.0 else c1))
        if lead == 0.0:
            return np.inf
        t_max = 1.0 + max(abs(c3), abs(c2), abs(c1), abs(c0)) / abs(lead)
    # Monotone pieces of f on [0, t_max]: its critical points are the roots of f'.
    n_c, x1, x2, x3 = _cubic_roots_in(4.0 * c4, 3.0 * c3, 2.0 * c2, c1, 0.0, t_max)
    a = 0.0
    fa, _ = _poly(c4, c3, c2, c1, c0, a)
    for k in range(n_c + 1):
        b = t_max
        if k < n_c:
            b = x1 if k == 0 else (x2 if k == 1 else x3)
        fb, _ = _poly(c4, c3, c2, c1, c0, b)
        _, slope = _poly(c4, c3, c2, c1, c0, 0.5 * (a + b))
        if slope < 0.0 and fb <= tol0:
            if fa <= tol0:
                return a  # touching where this falling piece starts
            if fb <= 0.0:
                return polish_root(c4, c3, c2, c1, c0, a, b)
            return b  # a graze: the minimum is within the touch tolerance
        a, fa = b, fb
    return np.inf


@inlined
def first_entering_root(c4, c3, c2, c1, c0, t_max, f_scale, t_scale):
    """First t in [0, t_max] where the gap polynomial f(t) = sum c_k t^k falls to zero, else inf
    (t_max may be inf).

    f is a gap function in units of f_scale (positive apart, negative in overlap), t_scale a time
    unit of the motion; coefficients within ZERO_TOL of rounding (see the module) are contact at
    t = 0. Starting in contact (c0 within tolerance), the lowest non-zero coefficient decides: a
    negative one closes the contact at once (returns 0), a positive one separates, and the next
    root is searched past 0. A local minimum of f within ZERO_TOL * f_scale of zero is a touch
    (a grazing tangency or a double root) at that minimum.
    """
    return _first_root(c4, c3, c2, c1, c0, t_max, f_scale, t_scale, False)


@kernel
def flight_state(px, py, pz, vx, vy, vz, g, t):
    """Position and velocity after a drag-free flight of duration t from (p, v)."""
    return (
        px + vx * t,
        py + vy * t,
        pz + (vz - 0.5 * g * t) * t,
        vx,
        vy,
        vz - g * t,
    )


@kernel
def _time_scale(speed, g, length):
    """Time unit of a flight: a length over the speed scale |v| + sqrt(g length)."""
    return length / (speed + math.sqrt(g * length))


@kernel
def sphere_touch_time(px, py, pz, vx, vy, vz, g, cx, cy, cz, rr, t_max, released):
    """First time in [0, t_max] at which a sphere on the parabola from (p, v) under gravity g
    comes within rr (the sum of the radii) of the centre c, else inf.

    The gap |p(t) - c|^2 - rr^2 is the quartic with coefficients g^2/4, -g v_z, |v|^2 - g d_z,
    2 d.v and |d|^2 - rr^2 (d = p - c), solved by first_entering_root. released: the sphere is
    a contact at p that the caller's support problem has let go (see the module): its root at
    t = 0 is skipped unless the third-order term -g v_z closes it.
    """
    dx, dy, dz = px - cx, py - cy, pz - cz
    v2 = vx * vx + vy * vy + vz * vz
    c4 = 0.25 * g * g
    c3 = -g * vz
    c2 = v2 - g * dz
    c1 = 2.0 * (dx * vx + dy * vy + dz * vz)
    c0 = dx * dx + dy * dy + dz * dz - rr * rr
    return _first_root(
        c4, c3, c2, c1, c0, t_max, rr * rr, _time_scale(math.sqrt(v2), g, rr), released
    )


@kernel
def plane_touch_time(px, py, pz, vx, vy, vz, g, nx, ny, nz, offset, r, t_max, released):
    """First time in [0, t_max] at which a sphere of radius r on the parabola from (p, v) touches
    the plane of unit normal n and offset o (gap n . p - o - r, as in kernels/container.py),
    else inf. The floor z = 0 is n = e_z, o = 0. released: as for sphere_touch_time."""
    gap = nx * px + ny * py + nz * pz - offset - r
    rate = nx * vx + ny * vy + nz * vz
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    return _first_root(
        0.0, 0.0, -0.5 * g * nz, rate, gap, t_max, r, _time_scale(speed, g, r), released
    )


@kernel
def drag_state(px, py, pz, vx, vy, vz, g, tau, t):
    """Position and velocity after a flight of duration t under gravity g and linear drag of
    relaxation time tau: v(t) = v_inf + (v0 - v_inf) e^(-t/tau), v_inf = -g tau e_z."""
    e = math.exp(-t / tau)
    one_minus = -math.expm1(-t / tau)  # 1 - e, accurate for t << tau
    w = vz + g * tau  # v0 - v_inf, z component (x and y: v0 itself)
    return (
        px + tau * vx * one_minus,
        py + tau * vy * one_minus,
        pz - g * tau * t + tau * w * one_minus,
        vx * e,
        vy * e,
        -g * tau + w * e,
    )


@kernel
def _drag_plane_gap(h0, rate_inf, amp, tau, t):
    """Gap h0 + rate_inf t + amp (1 - e^(-t/tau)) to a plane along a drag flight, and its rate."""
    e = math.exp(-t / tau)
    return h0 + rate_inf * t - amp * math.expm1(-t / tau), rate_inf + amp * e / tau


@kernel
def _drag_plane_root(h0, rate_inf, amp, tau, lo, hi):
    """Root of the plane gap in [lo, hi] with gap(lo) > 0 >= gap(hi): Newton-bisection, then the
    last float with a non-negative gap."""
    t = 0.5 * (lo + hi)
    for _ in range(MAX_POLISH):
        h, dh = _drag_plane_gap(h0, rate_inf, amp, tau, t)
        if h == 0.0:
            return t
        if h > 0.0:
            lo = t
        else:
            hi = t
        t_new = t - h / dh if dh != 0.0 else lo
        if t_new <= lo or t_new >= hi:
            t_new = 0.5 * (lo + hi)
        if t_new == t or hi - lo <= 4e-16 * hi:
            break
        t = t_new
    for _ in range(64):
        h, _ = _drag_plane_gap(h0, rate_inf, amp, tau, t)
        if h >= 0.0 or t <= lo:
            return t
        t = np.nextafter(t, lo)
    return lo


@kernel
def drag_plane_touch_time(px, py, pz, vx, vy, vz, g, tau, nx, ny, nz, offset, r, t_max):
    """plane_touch_time for a flight with linear drag (relaxation time tau), else inf.

    The gap h(t) = h0 + (n . v_inf) t + tau n . (v0 - v_inf) (1 - e^(-t/tau)) is convex or
    concave, so it has at most one critical point, in closed form; the pieces either side are
    monotone. In contact at t = 0 the rate decides (within rounding, the curvature).
    """
    h0 = nx * px + ny * py + nz * pz - offset - r
    rate_inf = -g * tau * nz
    amp = tau * (nx * vx + ny * vy + nz * (vz + g * tau))
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    t_scale = _time_scale(speed, g, r)
    tol = ZERO_TOL * r
    rate0 = rate_inf + amp / tau
    if h0 <= tol:
        h0 = 0.0
        if rate0 < -tol / t_scale:
            return 0.0
        if rate0 <= tol / t_scale and amp > 0.0:
            return 0.0  # grazing and curving in (h'' = -amp / tau^2)
    # Critical point: rate_inf + amp e^(-t/tau) / tau = 0.
    b = t_max
    if amp != 0.0 and -rate_inf * tau / amp > 0.0:
        tc = -tau * math.log(-rate_inf * tau / amp)
        if 0.0 < tc < t_max:
            b = tc
    a = 0.0
    ha = h0
    for k in range(2):
        if k == 1:
            if b >= t_max:
                break
            a, b = b, t_max
            ha, _ = _drag_plane_gap(h0, rate_inf, amp, tau, a)
        hb, _ = _drag_plane_gap(h0, rate_inf, amp, tau, b)
        _, slope = _drag_plane_gap(h0, rate_inf, amp, tau, 0.5 * (a + b))
        if slope < 0.0 and hb <= tol:
            if ha <= tol:
                return a
            if hb <= 0.0:
                return _drag_plane_root(h0, rate_inf, amp, tau, a, b)
            return b
    return np.inf


@kernel
def drag_sphere_touch_time(px, py, pz, vx, vy, vz, g, tau, cx, cy, cz, rr, t_max):
    """sphere_touch_time for a flight with linear drag (relaxation time tau), else inf.

    Conservative advancement: with G the gap |p - c| - rr, G' its rate and M a bound on its
    second derivative over the whole flight (|p''| + |p'|^2 / rr: the speed and acceleration of a
    drag flight are largest at one of its ends), G(t + s) >= G + G' s - M s^2 / 2, so the step
    to the positive root of that bound never passes a contact. Near a contact the steps converge
    like Newton's; the flight stops within ZERO_TOL * rr of it, always outside.
    """
    w_z = vz + g * tau
    v_max = max(math.sqrt(vx * vx + vy * vy + vz * vz), g * tau)
    a_max = math.sqrt(vx * vx + vy * vy + w_z * w_z) / tau
    m = a_max + v_max * v_max / rr
    tol = ZERO_TOL * rr
    t_scale = _time_scale(v_max, g, rr)
    t = 0.0
    x, y, z, ux, uy, uz = px, py, pz, vx, vy, vz
    leaving = False  # started in contact and separating: not yet clear of the tolerance band
    for step in range(MAX_ADVANCE):
        dx, dy, dz = x - cx, y - cy, z - cz
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        gap = dist - rr
        rate = (dx * ux + dy * uy + dz * uz) / dist
        if step == 0 and gap <= tol:
            if rate < -tol / t_scale:
                return 0.0
            if rate <= tol / t_scale:
                # Grazing at t = 0: the gap's curvature, (|v|^2 - rate^2) / dist + n . a.
                ax, ay, az = -ux / tau, -uy / tau, -g - uz / tau
                curv = (ux * ux + uy * uy + uz * uz - rate * rate) / dist + (
                    dx * ax + dy * ay + dz * az
                ) / dist
                if curv < 0.0:
                    return 0.0
            leaving = True
        if leaving and gap > tol:
            leaving = False
        if leaving:
            if rate < -tol / t_scale:
                return t  # it turned back into the contact before clearing it
            s = 1e-6 * t_scale  # a step this short cannot pass into the contact and out
        elif gap <= tol:
            return t
        else:
            s = (rate + math.sqrt(rate * rate + 2.0 * m * gap)) / m
        if t >= t_max:
            return np.inf
        t = min(t + s, t_max)
        x, y, z, ux, uy, uz = drag_state(px, py, pz, vx, vy, vz, g, tau, t)
    return -1.0
