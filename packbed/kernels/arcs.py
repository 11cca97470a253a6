"""Closed forms along a path's arc Q + rho (cos s u + sin s v): the gap to a sphere, the range of a
coordinate over a piece of the arc, and the normal forces of a groove's supports, each as the
coefficients (D, A, B) of a sinusoid D + A cos s + B sin s whose roots packbed.kernels.geometry
finds.
"""

import math

from packbed.kernels.jit import kernel


@kernel
def sphere_arc_coefficients(qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, cx, cy, cz, rr):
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
def arc_extent(q, rho, uk, vk, c0, n0, c1, n1):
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


@kernel
def normal_z_terms(qz, rho, px, py, pz, cx, cy, cz):
    """(alpha, beta) with the vertical component of the contact normal of a sphere support
    centred at c equal to alpha + beta (cos s u_z + sin s v_z) along the arc through p."""
    dist = math.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2)
    return (qz - cz) / dist, rho / dist


@kernel
def groove_release_coefficients(cos_gamma, uz, vz, alpha_k, beta_k, alpha_o, beta_o):
    """(D, A, B) of the normal force on support k of a groove with support o along the arc.

    The force is proportional (by a positive factor) to n_k,z - cos(gamma) n_o,z, with
    cos(gamma) = n_k . n_o constant on the groove circle; each n_z is alpha + beta times the
    arc's unit height (see normal_z_terms; alpha = beta = 0 for a wall).
    """
    b = beta_k - cos_gamma * beta_o
    return alpha_k - cos_gamma * alpha_o, b * uz, b * vz
