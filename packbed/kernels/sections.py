"""Exact sections of spheres by planes and slabs, clipped to an axis-aligned window.

Coordinates are named for a cut normal to axis ``a``: ``a`` is the coordinate along the profile
axis, ``(u, v)`` the two transverse coordinates, and the window is ``[u0, u1] x [v0, v1]``.
Spheres come grouped by radius class and, inside each group, sorted by ``a`` (see
``packbed.profiles``), so each plane or slab only visits the spheres whose ``a`` lies within the
group's largest radius of it.

Everything is closed form. Disc-rectangle areas come from the integral of the clipped chord,
sqrt(r^2 - t^2). Sphere-box volumes are a spherical zone when the sphere's transverse extent lies
inside the window, otherwise an inclusion-exclusion of ball-corner volumes
vol(ball & {x >= a, y >= b, z >= c}), each the exact x-integral of a clipped quarter-disc area
(arctangents and square roots only). Both are exact to rounding (~1e-15 r^2, ~1e-14 r^3).
"""

from math import asin, atan2, pi, sqrt

import numpy as np

from packbed.kernels.jit import kernel


@kernel
def _half_chord_integral(t, rho):
    """Integral of sqrt(rho^2 - s^2) for s from 0 to t, with t clamped to [-rho, rho]."""
    if t >= rho:
        return 0.25 * pi * rho * rho
    if t <= -rho:
        return -0.25 * pi * rho * rho
    return 0.5 * (t * sqrt(rho * rho - t * t) + rho * rho * asin(t / rho))


@kernel
def _quadrant_area_upper(a, b, rho):
    """Area of the disc of radius rho centred at the origin within {x <= a, y <= b}, b >= 0."""
    if b >= rho:
        return 0.5 * pi * rho * rho + 2.0 * _half_chord_integral(a, rho)
    ac = min(max(a, -rho), rho)
    w = sqrt(rho * rho - b * b)
    # integral over x <= ac of h(x) + min(b, h(x)), h the half chord
    lower = _half_chord_integral(ac, rho) + 0.25 * pi * rho * rho
    upper = (
        _half_chord_integral(min(ac, -w), rho)
        + 0.25 * pi * rho * rho
        + b * (min(max(ac, -w), w) + w)
        + _half_chord_integral(max(ac, w), rho)
        - _half_chord_integral(w, rho)
    )
    return lower + upper


@kernel
def _quadrant_area(a, b, rho):
    """Area of the disc of radius rho centred at the origin within {x <= a, y <= b}."""
    if b >= 0.0:
        return _quadrant_area_upper(a, b, rho)
    # reflect y -> -y: the part of {x <= a} with y > b is the part with y < -b
    half = 0.5 * pi * rho * rho + 2.0 * _half_chord_integral(a, rho)
    return half - _quadrant_area_upper(a, -b, rho)


@kernel
def disc_rect_area(cu, cv, rho, u0, u1, v0, v1):
    """Exact area of the disc (centre (cu, cv), radius rho) inside the rectangle [u0,u1]x[v0,v1].

    Inclusion-exclusion over the four corners of the quadrant area, which is the closed-form
    integral of the clipped chord; covers every case (inside, cut, corner cut, rectangle inside).
    """
    if rho <= 0.0 or u1 <= u0 or v1 <= v0:
        return 0.0
    if cu + rho <= u0 or cu - rho >= u1 or cv + rho <= v0 or cv - rho >= v1:
        return 0.0
    if cu - rho >= u0 and cu + rho <= u1 and cv - rho >= v0 and cv + rho <= v1:
        return pi * rho * rho
    area = (
        _quadrant_area(u1 - cu, v1 - cv, rho)
        - _quadrant_area(u0 - cu, v1 - cv, rho)
        - _quadrant_area(u1 - cu, v0 - cv, rho)
        + _quadrant_area(u0 - cu, v0 - cv, rho)
    )
    return min(max(area, 0.0), pi * rho * rho, (u1 - u0) * (v1 - v0))


@kernel
def sphere_plane_area(ca, cu, cv, r, a, u0, u1, v0, v1):
    """Area of the section of one sphere by the plane at ``a``, clipped to the window."""
    d = a - ca
    rho2 = r * r - d * d
    if rho2 <= 0.0:
        return 0.0
    return disc_rect_area(cu, cv, sqrt(rho2), u0, u1, v0, v1)


@kernel
def _corner_antiderivative(x, b, c, r):
    """Antiderivative in x of the area of {y >= b, z >= c} in the section disc at x (b, c >= 0).

    Integrating the clipped quarter-disc area term by term gives T(x) = r^2 x - x^3/3 times
    angles, plus elementary terms; arcsines are written as atan2 so the limits are continuous.
    """
    t = r * r * x - x * x * x / 3.0
    out = 0.25 * pi * t + b * c * x
    for p in (b, c):
        w = sqrt(max(r * r - x * x - p * p, 0.0))
        out += (
            -0.5 * t * atan2(p, w)
            - p * (3.0 * r * r - p * p) / 6.0 * atan2(x, w)
            - p * x * w / 3.0
            + r * r * r / 3.0 * atan2(p * x, r * w)
        )
    return out


@kernel
def _corner_volume(a, b, c, r):
    """Volume of the ball of radius r at the origin in {x >= a, y >= b, z >= c}, a, b, c >= 0."""
    rest = r * r - b * b - c * c
    if a * a >= rest:
        return 0.0
    return _corner_antiderivative(sqrt(rest), b, c, r) - _corner_antiderivative(a, b, c, r)


@kernel
def _reflections(b):
    """Terms (count, coefficients, bounds) replacing a half-space bound b by non-negative ones."""
    if b >= 0.0:
        return 1, (1.0, 0.0), (b, 0.0)
    return 2, (2.0, -1.0), (0.0, -b)


@kernel
def _upper_volume(a, b, c, r):
    """Volume of the ball of radius r at the origin within {x >= a, y >= b, z >= c}, any signs.

    A negative bound is reflected, {x >= a} = {all x} - {x < a}, and the unbounded part is twice
    the part with x >= 0: U(a, .) = 2 U(0, .) - U(-a, .). Expanding every negative bound this way
    leaves corner volumes with non-negative bounds only.
    """
    if a >= r or b >= r or c >= r:
        return 0.0
    na, ka, qa = _reflections(max(a, -r))
    nb, kb, qb = _reflections(max(b, -r))
    nc, kc, qc = _reflections(max(c, -r))
    total = 0.0
    for i in range(na):
        for j in range(nb):
            for k in range(nc):
                total += ka[i] * kb[j] * kc[k] * _corner_volume(qa[i], qb[j], qc[k], r)
    return total


@kernel
def sphere_box_volume(ca, cu, cv, r, a0, a1, u0, u1, v0, v1):
    """Exact volume of one sphere inside the box [a0,a1] x [u0,u1] x [v0,v1].

    Closed form throughout: a spherical zone when the sphere's transverse extent lies inside the
    window, otherwise inclusion-exclusion of the eight corner regions {x >= ., y >= ., z >= .}.
    """
    lo = max(a0, ca - r)
    hi = min(a1, ca + r)
    if hi <= lo:
        return 0.0
    if cu + r <= u0 or cu - r >= u1 or cv + r <= v0 or cv - r >= v1:
        return 0.0
    if cu - r >= u0 and cu + r <= u1 and cv - r >= v0 and cv + r <= v1:
        t0 = lo - ca
        t1 = hi - ca
        return pi * (r * r * (t1 - t0) - (t1 * t1 * t1 - t0 * t0 * t0) / 3.0)
    ab = (lo - ca, hi - ca)
    ub = (u0 - cu, u1 - cu)
    vb = (v0 - cv, v1 - cv)
    total = 0.0
    for i in range(2):
        for j in range(2):
            for k in range(2):
                sign = 1.0 if (i + j + k) % 2 == 0 else -1.0
                total += sign * _upper_volume(ab[i], ub[j], vb[k], r)
    box = (hi - lo) * (min(u1, cu + r) - max(u0, cu - r)) * (min(v1, cv + r) - max(v0, cv - r))
    return min(max(total, 0.0), box)


@kernel
def _candidate_range(a, start, stop, lo, hi):
    """Indices [i0, i1) of the sorted group a[start:stop] with lo <= a <= hi."""
    seg = a[start:stop]
    i0 = start + np.searchsorted(seg, lo, side="left")
    i1 = start + np.searchsorted(seg, hi, side="right")
    return i0, i1


@kernel
def plane_solid_areas(a, u, v, r, group_start, group_rmax, positions, u0, u1, v0, v1):
    """Solid area of the plane at each of ``positions`` inside the window [u0,u1] x [v0,v1].

    ``a, u, v, r`` are grouped (``group_start`` offsets, ``group_rmax`` largest radius of each
    group) and sorted by ``a`` within each group.
    """
    out = np.zeros(positions.size)
    for k in range(positions.size):
        x = positions[k]
        acc = 0.0
        for g in range(group_rmax.size):
            rm = group_rmax[g]
            i0, i1 = _candidate_range(a, group_start[g], group_start[g + 1], x - rm, x + rm)
            for i in range(i0, i1):
                acc += sphere_plane_area(a[i], u[i], v[i], r[i], x, u0, u1, v0, v1)
        out[k] = acc
    return out


@kernel
def slab_solid_volumes(a, u, v, r, group_start, group_rmax, lows, highs, u0, u1, v0, v1):
    """Solid volume of each slab [lows[k], highs[k]] x window, grouped spheres as above."""
    out = np.zeros(lows.size)
    for k in range(lows.size):
        lo = lows[k]
        hi = highs[k]
        acc = 0.0
        for g in range(group_rmax.size):
            rm = group_rmax[g]
            i0, i1 = _candidate_range(a, group_start[g], group_start[g + 1], lo - rm, hi + rm)
            for i in range(i0, i1):
                acc += sphere_box_volume(a[i], u[i], v[i], r[i], lo, hi, u0, u1, v0, v1)
        out[k] = acc
    return out
