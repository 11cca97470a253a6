"""Exact sections of spheres by surfaces coaxial with a tube: cylinders, vertical lines, discs.

A sphere (centre at distance s from the tube axis and height zc, radius a) meets the cylinder of
radius rho in a closed curve. At angle psi from the sphere's azimuth the cylinder is inside the
sphere for |z - zc| < h(psi), h^2 = a^2 - rho^2 - s^2 + 2 rho s cos(psi). With
A = a^2 - (rho - s)^2 (h^2 at psi = 0), c = a^2 - (rho + s)^2 (h^2 at psi = pi) and P = 4 rho s,
h^2 = A - P sin^2(psi / 2). The solid area inside a z window follows from
I(t) = integral_0^pi min(t, h) dpsi, split where h = t (a closed-form angle); the pieces are
complete and incomplete elliptic integrals, written in Carlson's symmetric forms R_F and R_D with
positive terms only (no cancellation). Shell volumes integrate these areas over rho by
double-exponential quadrature between the radii where the area is not analytic. Disc sections
are lens areas, closed form.
"""

from math import atan2, cosh, exp, pi, sinh, sqrt

import numpy as np

from packbed.kernels.jit import kernel

# Carlson's duplication stops when the arguments agree to this (the series then errs < 1e-16).
_RF_TOL = 2.0e-3
_RD_TOL = 1.5e-3
# Double-exponential (tanh-sinh) rule: step and half-range in t of the nodes.
_DE_STEP = 1.0 / 8.0
_DE_TMAX = 3.3


@kernel
def carlson_rf(x, y, z):
    """Carlson's R_F(x, y, z) for x, y, z >= 0, at most one zero (duplication, series)."""
    for _ in range(200):
        mu = (x + y + z) / 3.0
        dx = 1.0 - x / mu
        dy = 1.0 - y / mu
        dz = 1.0 - z / mu
        if max(abs(dx), abs(dy), abs(dz)) < _RF_TOL:
            break
        sx = sqrt(x)
        sy = sqrt(y)
        sz = sqrt(z)
        lam = sx * (sy + sz) + sy * sz
        x = 0.25 * (x + lam)
        y = 0.25 * (y + lam)
        z = 0.25 * (z + lam)
    e2 = dx * dy - dz * dz
    e3 = dx * dy * dz
    return (1.0 + (e2 / 24.0 - 0.1 - 3.0 * e3 / 44.0) * e2 + e3 / 14.0) / sqrt(mu)


@kernel
def carlson_rd(x, y, z):
    """Carlson's R_D(x, y, z) = R_J(x, y, z, z) for x, y >= 0 (at most one zero), z > 0."""
    total = 0.0
    scale = 1.0
    for _ in range(200):
        mu = (x + y + 3.0 * z) / 5.0
        dx = 1.0 - x / mu
        dy = 1.0 - y / mu
        dz = 1.0 - z / mu
        if max(abs(dx), abs(dy), abs(dz)) < _RD_TOL:
            break
        sx = sqrt(x)
        sy = sqrt(y)
        sz = sqrt(z)
        lam = sx * (sy + sz) + sy * sz
        total += scale / (sz * (z + lam))
        scale *= 0.25
        x = 0.25 * (x + lam)
        y = 0.25 * (y + lam)
        z = 0.25 * (z + lam)
    # Carlson (1995): X = dx, Y = dy, Z = dz with X + Y + 3 Z = 0
    xy = dx * dy
    z2 = dz * dz
    e2 = xy - 6.0 * z2
    e3 = (3.0 * xy - 8.0 * z2) * dz
    e4 = 3.0 * (xy - z2) * z2
    e5 = xy * z2 * dz
    series = (1.0 - 3.0 * e2 / 14.0 + e3 / 6.0 + 9.0 * e2 * e2 / 88.0 - 3.0 * e4 / 22.0
              - 9.0 * e2 * e3 / 52.0 + 3.0 * e5 / 26.0)
    return 3.0 * total + scale * series / (mu * sqrt(mu))


@kernel
def _full_integral(big_a, c, p):
    """integral_0^pi h dpsi for A > 0 (the unclipped half-curve; see the module docstring)."""
    if c < 0.0:
        return 2.0 / 3.0 * big_a * (-c) * carlson_rd(0.0, p, -c)
    if c == 0.0:
        return 2.0 * sqrt(big_a)
    return 2.0 * c * (carlson_rf(0.0, big_a, c) + p / 3.0 * carlson_rd(0.0, big_a, c))


@kernel
def _tail(uu, vv, tau2, big_a, c, p):
    """integral of h dpsi from the angle psi_0 where h^2 = tau2 to the end of the curve (h = 0
    for c < 0, psi = pi for c >= 0), given uu = P sin^2(psi_0 / 2) = A - tau2 and
    vv = P cos^2(psi_0 / 2) = tau2 - c, each computed without cancellation by the caller."""
    if tau2 <= 0.0 or vv <= 0.0:
        return 0.0
    tau = sqrt(tau2)
    if c < 0.0:
        return 2.0 / 3.0 * tau2 * tau / sqrt(big_a) * (-c) * carlson_rd(-c * uu / big_a, vv, -c)
    if c == 0.0:
        return 2.0 * tau2 / (sqrt(big_a) + sqrt(uu))
    x = c * uu / p
    return 2.0 * sqrt(vv / p) * c * (carlson_rf(x, tau2, c) + vv / 3.0 * carlson_rd(x, tau2, c))


@kernel
def _clipped_integral(t, big_a, c, p):
    """I(t) = integral_0^pi min(t, h) dpsi for t >= 0 and A > 0."""
    t2 = t * t
    if t2 >= big_a:
        return _full_integral(big_a, c, p)
    if t2 <= c:
        return pi * t
    # h > t for psi < psi_t: sin^2(psi_t / 2) = (A - t^2) / P, cos^2(psi_t / 2) = (t^2 - c) / P
    psi_t = 2.0 * atan2(sqrt(big_a - t2), sqrt(t2 - c))
    return t * psi_t + _tail(big_a - t2, t2 - c, t2, big_a, c, p)


@kernel
def _from_angle(psi, t, big_a, c, p):
    """integral_psi^pi min(t, h) dpsi' for 0 <= psi <= pi, t >= 0 and A > 0."""
    if p == 0.0:  # sphere on the axis: h = sqrt(A) all round
        return min(t, sqrt(big_a)) * (pi - psi)
    u = np.sin(0.5 * psi)
    v = np.cos(0.5 * psi)
    uu = p * u * u
    vv = p * v * v
    # h^2 = A - P u^2 = c + P v^2, from the smaller of the two terms (no cancellation)
    tau2 = big_a - uu if u * u <= 0.5 else c + vv
    if tau2 <= t * t:
        return _tail(uu, vv, tau2, big_a, c, p)
    # h > t from psi to psi_t, where h = t
    return _clipped_integral(t, big_a, c, p) - t * psi


@kernel
def _two_sum(x, y):
    """x + y as a rounded sum and its exact rounding error (Knuth)."""
    total = x + y
    v = total - x
    return total, (x - (total - v)) + (y - v)


@kernel
def sphere_cylinder_area(rho, s, zc, a, z0, z1):
    """Area of the cylinder of radius rho (coaxial with the tube) inside the sphere and the window
    z0 <= z <= z1; s is the distance of the sphere's centre from the axis."""
    if rho <= 0.0 or z1 <= z0:
        return 0.0
    # A and c as products of differences, rho -+ s carried exactly (two-sum): a tangency
    # (A or c near 0) then costs no digits beyond those of the inputs
    d, d_err = _two_sum(rho, -s)
    big_a = ((a - d) - d_err) * ((a + d) + d_err)
    if big_a <= 0.0:
        return 0.0
    lo = z0 - zc
    hi = z1 - zc
    if lo >= a or hi <= -a:
        return 0.0
    e, e_err = _two_sum(rho, s)
    c = ((a - e) - e_err) * ((a + e) + e_err)
    p = 4.0 * rho * s
    total = 0.0
    if hi > 0.0:
        total += _clipped_integral(hi, big_a, c, p)
    elif hi < 0.0:
        total -= _clipped_integral(-hi, big_a, c, p)
    if lo > 0.0:
        total -= _clipped_integral(lo, big_a, c, p)
    elif lo < 0.0:
        total += _clipped_integral(-lo, big_a, c, p)
    return max(2.0 * rho * total, 0.0)


@kernel
def _signed_from_axis(psi, t, big_a, c, p):
    """integral_0^psi min(t, h) dpsi' for -pi <= psi <= pi (h is even in psi)."""
    if psi >= 0.0:
        return _from_angle(0.0, t, big_a, c, p) - _from_angle(psi, t, big_a, c, p)
    return _from_angle(-psi, t, big_a, c, p) - _from_angle(0.0, t, big_a, c, p)


@kernel
def _arc_chords(psi1, psi2, t, big_a, c, p):
    """integral_{psi1}^{psi2} min(t, h) dpsi for -pi <= psi1 <= psi2 <= pi."""
    return _signed_from_axis(psi2, t, big_a, c, p) - _signed_from_axis(psi1, t, big_a, c, p)


@kernel
def sphere_sector_area(rho, s, zc, a, psi1, psi2, z0, z1):
    """Area of the cylinder of radius rho inside the sphere, the window z0 <= z <= z1 and the
    angles psi1 <= psi <= psi2 from the sphere's azimuth (-pi <= psi1 <= psi2 <= pi)."""
    if rho <= 0.0 or z1 <= z0 or psi2 <= psi1:
        return 0.0
    d, d_err = _two_sum(rho, -s)
    big_a = ((a - d) - d_err) * ((a + d) + d_err)
    lo = z0 - zc
    hi = z1 - zc
    if big_a <= 0.0 or lo >= a or hi <= -a:
        return 0.0
    e, e_err = _two_sum(rho, s)
    c = ((a - e) - e_err) * ((a + e) + e_err)
    p = 4.0 * rho * s
    total = 0.0
    if hi > 0.0:
        total += _arc_chords(psi1, psi2, hi, big_a, c, p)
    elif hi < 0.0:
        total -= _arc_chords(psi1, psi2, -hi, big_a, c, p)
    if lo > 0.0:
        total -= _arc_chords(psi1, psi2, lo, big_a, c, p)
    elif lo < 0.0:
        total += _arc_chords(psi1, psi2, -lo, big_a, c, p)
    return max(rho * total, 0.0)


@kernel
def sector_solid_areas(x, y, z, r, cx, cy, rho, edges, z0, z1):
    """Solid area of the cylinder of radius rho about (cx, cy) in each sector edges[k] <= phi <=
    edges[k + 1] (ascending, spanning at most 2 pi) and z0 <= z <= z1, over the spheres."""
    out = np.zeros(edges.size - 1)
    for i in range(r.size):
        ri = r[i]
        if z[i] + ri <= z0 or z[i] - ri >= z1:
            continue
        s = sqrt((x[i] - cx) ** 2 + (y[i] - cy) ** 2)
        if abs(s - rho) >= ri:
            continue
        phi_c = atan2(y[i] - cy, x[i] - cx)
        for k in range(edges.size - 1):
            width = edges[k + 1] - edges[k]
            psi1 = (edges[k] - phi_c + pi) % (2.0 * pi) - pi
            if psi1 + width <= pi:
                out[k] += sphere_sector_area(rho, s, z[i], ri, psi1, psi1 + width, z0, z1)
            else:  # the sector wraps past psi = pi
                out[k] += sphere_sector_area(rho, s, z[i], ri, psi1, pi, z0, z1)
                out[k] += sphere_sector_area(rho, s, z[i], ri, -pi, psi1 + width - 2.0 * pi,
                                             z0, z1)
    return out


@kernel
def cylinder_solid_areas(x, y, z, r, cx, cy, rhos, z0, z1):
    """Solid area of each cylinder of radius rhos[p] (ascending) about the axis (cx, cy) inside
    z0 <= z <= z1, summed over the spheres (x, y, z, r) in index order."""
    out = np.zeros(rhos.size)
    for i in range(r.size):
        ri = r[i]
        if z[i] + ri <= z0 or z[i] - ri >= z1:
            continue
        s = sqrt((x[i] - cx) ** 2 + (y[i] - cy) ** 2)
        p0 = np.searchsorted(rhos, s - ri, side="right")
        p1 = np.searchsorted(rhos, s + ri, side="left")
        for p in range(p0, p1):
            out[p] += sphere_cylinder_area(rhos[p], s, z[i], ri, z0, z1)
    return out


@kernel
def _de_rule():
    """Nodes d in (0, 1/2] (distance from the nearer end of [0, 1]) and weights of the tanh-sinh
    rule on [0, 1], one half: node k serves both ends, k = 0 the midpoint (weight halved)."""
    n = int(_DE_TMAX / _DE_STEP) + 1
    nodes = np.empty(n)
    weights = np.empty(n)
    for k in range(n):
        t = k * _DE_STEP
        u = 0.5 * pi * sinh(t)
        d = 1.0 / (1.0 + exp(2.0 * u))
        nodes[k] = d
        weights[k] = _DE_STEP * pi * cosh(t) * d * (1.0 - d)
    weights[0] *= 0.5
    return nodes, weights


@kernel
def _area_integral(r0, r1, s, zc, a, z0, z1, nodes, weights):
    """integral_{r0}^{r1} of sphere_cylinder_area d rho on a piece where it is analytic inside."""
    w = r1 - r0
    total = 0.0
    for k in range(nodes.size):
        d = nodes[k] * w
        total += weights[k] * (sphere_cylinder_area(r0 + d, s, zc, a, z0, z1)
                               + sphere_cylinder_area(r1 - d, s, zc, a, z0, z1))
    return total * w


@kernel
def _breakpoints(s, zc, a, z0, z1):
    """The radii where the clipped area is not analytic: |s - q| and s + q for q = a and for the
    section radii sqrt(a^2 - t^2) at the window's edges t = z0 - zc, z1 - zc inside the sphere."""
    out = np.empty(6)
    n = 0
    for t in (0.0, z0 - zc, z1 - zc):
        if abs(t) < a:
            q = sqrt((a - t) * (a + t))
            out[n] = abs(s - q)
            out[n + 1] = s + q
            n += 2
    return np.sort(out[:n])


@kernel
def sphere_shell_volume(rho0, rho1, s, zc, a, z0, z1, nodes, weights):
    """Volume of the sphere inside rho0 <= rho <= rho1, z0 <= z <= z1: a spherical zone if the
    shell holds the sphere's whole radial extent, else the cylinder areas integrated over rho,
    piece by piece between the breakpoints (double-exponential rule)."""
    lo = max(rho0, s - a, 0.0)
    hi = min(rho1, s + a)
    if hi <= lo or z1 <= z0 or z1 <= zc - a or z0 >= zc + a:
        return 0.0
    if s + a <= rho1 and (s - a >= rho0 or rho0 <= 0.0):
        # the whole sphere lies in the shell: a spherical zone between the window's planes
        t0 = max(z0 - zc, -a)
        t1 = min(z1 - zc, a)
        return pi * (a * a * (t1 - t0) - (t1 * t1 * t1 - t0 * t0 * t0) / 3.0)
    total = 0.0
    start = lo
    for b in _breakpoints(s, zc, a, z0, z1):
        if b > start and b < hi:
            total += _area_integral(start, b, s, zc, a, z0, z1, nodes, weights)
            start = b
    total += _area_integral(start, hi, s, zc, a, z0, z1, nodes, weights)
    return total


@kernel
def shell_solid_volumes(x, y, z, r, cx, cy, lows, highs, z0, z1):
    """Solid volume of each shell lows[k] <= rho <= highs[k] (both ascending; shells may overlap)
    about the axis (cx, cy) inside z0 <= z <= z1, over the spheres (x, y, z, r) in index order."""
    nodes, weights = _de_rule()
    out = np.zeros(lows.size)
    for i in range(r.size):
        ri = r[i]
        if z[i] + ri <= z0 or z[i] - ri >= z1:
            continue
        s = sqrt((x[i] - cx) ** 2 + (y[i] - cy) ** 2)
        k0 = np.searchsorted(highs, s - ri, side="right")
        k1 = np.searchsorted(lows, s + ri, side="left")
        for k in range(k0, k1):
            out[k] += sphere_shell_volume(lows[k], highs[k], s, z[i], ri, z0, z1,
                                          nodes, weights)
    return out


@kernel
def line_solid_lengths(x, y, z, r, cx, cy, rho, phis, z0, z1):
    """Solid length of each vertical segment at radius rho and angle phis[k] about the axis
    (cx, cy), z0 <= z <= z1: the chords 2 h clipped to the window, summed over the spheres."""
    out = np.zeros(phis.size)
    px = cx + rho * np.cos(phis)
    py = cy + rho * np.sin(phis)
    for i in range(r.size):
        ri = r[i]
        if z[i] + ri <= z0 or z[i] - ri >= z1:
            continue
        s = sqrt((x[i] - cx) ** 2 + (y[i] - cy) ** 2)
        if abs(s - rho) >= ri:
            continue
        for k in range(phis.size):
            d2 = (px[k] - x[i]) ** 2 + (py[k] - y[i]) ** 2
            if d2 >= ri * ri:
                continue
            h = sqrt(ri * ri - d2)
            length = min(z[i] + h, z1) - max(z[i] - h, z0)
            if length > 0.0:
                out[k] += length
    return out


@kernel
def _segment(theta):
    """theta - sin(theta) cos(theta): twice the area of a circular segment of half-angle theta in
    a unit circle; a series below theta = 1/2, where the difference would cancel."""
    x = 2.0 * theta
    if x >= 1.0:
        return theta - 0.5 * np.sin(x)
    x2 = x * x
    term = x * x2 / 6.0
    total = 0.0
    for n in range(1, 10):
        total += term
        term *= -x2 / ((2 * n + 2) * (2 * n + 3))
    return 0.5 * total


@kernel
def disc_lens_area(q, s, big_r):
    """Area of the disc of radius q centred at distance s from the origin inside the disc of
    radius big_r centred at the origin (two circular segments, angles by atan2)."""
    if q <= 0.0 or big_r <= 0.0 or s >= q + big_r:
        return 0.0
    if s <= abs(big_r - q):
        m = min(q, big_r)
        return pi * m * m
    prod = (q + big_r - s) * (s + q - big_r) * (s - q + big_r) * (s + q + big_r)
    k = sqrt(max(prod, 0.0))
    alpha = atan2(k, (s - big_r) * (s + big_r) + q * q)
    beta = atan2(k, (s - q) * (s + q) + big_r * big_r)
    return q * q * _segment(alpha) + big_r * big_r * _segment(beta)


@kernel
def disc_solid_areas(x, y, z, r, cx, cy, heights, rho0, rho1):
    """Solid area of each plane z = heights[k] (ascending) inside the annulus rho0 <= rho <= rho1
    about the axis (cx, cy), over the spheres (x, y, z, r) in index order."""
    out = np.zeros(heights.size)
    for i in range(r.size):
        ri = r[i]
        s = sqrt((x[i] - cx) ** 2 + (y[i] - cy) ** 2)
        if s - ri >= rho1 or s + ri <= rho0:
            continue
        k0 = np.searchsorted(heights, z[i] - ri, side="right")
        k1 = np.searchsorted(heights, z[i] + ri, side="left")
        for k in range(k0, k1):
            dz = heights[k] - z[i]
            q2 = (ri - dz) * (ri + dz)
            if q2 <= 0.0:
                continue
            q = sqrt(q2)
            out[k] += disc_lens_area(q, s, rho1) - disc_lens_area(q, s, rho0)
    return out
