"""Adhesion: the coefficient K of a contact (eq. 2 of the paper) and the sticking test (eq. 3).

One definition of each formula, used by the deposition kernel and, called from Python, by
packbed.packing.HamakerAdhesion and the sweep's report of the derived K per size pair.
"""

import math

from packbed.kernels.jit import kernel

# Adhesion modes: the first entry of the adhesion array [mode, K, K_wall, beta, wall_flag,
# r_lo, r_hi]; a constant K acts only between two spheres whose radii both lie in
# [r_lo, r_hi] (some consecutive size classes; [0, inf]: every pair).
ADHESION_CONSTANT = 0
ADHESION_HAMAKER = 1


@kernel
def hamaker_force_ratio(beta, r_moving, r_support):
    """F_ad / (m g) of eq. (2) in packing units: beta r* / r^3, with the reduced radius
    r* = 2 r1 r2 / (r1 + r2), or r* = 2 r against a wall (r_support infinite)."""
    if math.isinf(r_support):
        r_star = 2.0 * r_moving
    else:
        r_star = 2.0 * r_moving * r_support / (r_moving + r_support)
    return beta * r_star / (r_moving * r_moving * r_moving)


@kernel
def pair_coefficient(mode, k, k_wall, beta, wall_flag, r_lo, r_hi, r_moving, r_support):
    """K of a contact from the adhesion array's entries (adhesion_coefficient) and the two
    radii (r_support infinite: a wall). Scalars only: where LLVM declines to inline it, the
    call costs no reference counts."""
    if math.isinf(r_support):
        if mode == ADHESION_CONSTANT:
            return k_wall
        if wall_flag == 0.0:
            return 0.0
        return min(1.0, hamaker_force_ratio(beta, r_moving, math.inf))
    if mode == ADHESION_CONSTANT:
        if r_moving < r_lo or r_moving > r_hi or r_support < r_lo or r_support > r_hi:
            return 0.0
        return k
    return min(1.0, hamaker_force_ratio(beta, r_moving, r_support))


@kernel
def adhesion_coefficient(r_moving, support, radii, adhesion):
    """K for the moving sphere touching a support (sphere index >= 0, or a wall id < 0).

    adhesion = [mode, K, K_wall, beta, wall_flag, r_lo, r_hi]: constant K and K_wall, or eq. (2)
    of the paper as K = min(1, F_ad / (m g)) (hamaker_force_ratio), for a wall only where
    wall_flag is set. A constant K acts only between two spheres whose radii both lie in
    [r_lo, r_hi] (consecutive size classes; [0, inf]: every pair); any other pair has K = 0.
    """
    r_support = math.inf if support < 0 else radii[support]
    return pair_coefficient(adhesion[0], adhesion[1], adhesion[2], adhesion[3], adhesion[4],
                            adhesion[5], adhesion[6], r_moving, r_support)


@kernel
def sticks(k, nz):
    """Adhesion test of eq. (3): the contact holds if sin(theta) <= K.

    theta is the angle between the contact normal and the vertical; K = 0 never sticks, K >= 1
    always does; below the support's equator (nz < 0) gravity pulls straight off the contact, so
    only K >= 1 holds there.
    """
    if k >= 1.0:
        return True
    if k <= 0.0 or nz < 0.0:
        return False
    return math.sqrt(max(0.0, 1.0 - nz * nz)) <= k
