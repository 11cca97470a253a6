"""Adhesion: the coefficient K of a contact (eq. 2 of the paper) and the sticking test (eq. 3).

One definition of each formula, used by the deposition kernel and, called from Python, by
packbed.packing.HamakerAdhesion and the sweep's report of the derived K per size pair.
"""

import math

from packbed.kernels.jit import kernel

# Adhesion modes: the first entry of the adhesion array [mode, K, K_wall, beta, wall_flag].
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
def adhesion_coefficient(r_moving, support, radii, adhesion):
    """K for the moving sphere touching a support (sphere index >= 0, or a wall id < 0).

    adhesion = [mode, K, K_wall, beta, wall_flag]: constant K and K_wall, or eq. (2) of the paper
    as K = min(1, F_ad / (m g)) (hamaker_force_ratio), for a wall only where wall_flag is set.
    """
    if adhesion[0] == ADHESION_CONSTANT:
        return adhesion[2] if support < 0 else adhesion[1]
    if support < 0:
        if adhesion[4] == 0.0:
            return 0.0
        return min(1.0, hamaker_force_ratio(adhesion[3], r_moving, math.inf))
    return min(1.0, hamaker_force_ratio(adhesion[3], r_moving, radii[support]))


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
