"""Adhesion: the coefficient K of a contact (eq. 2 of the paper) and the sticking test (eq. 3).

One definition of each formula, used by the deposition kernel and, called from Python, by
packbed.packing.HamakerAdhesion and the sweep's report of the derived K per size pair.
"""

import math

from packbed.kernels.jit import kernel

# Adhesion modes: the first entry of the adhesion array [mode, K, K_wall, beta, wall_flag,
# r_1, ...]; a constant K that acts only between some size classes lists their radii r_1, ...
# after the ADHESION_FIELDS fixed entries.
ADHESION_CONSTANT = 0
ADHESION_HAMAKER = 1
ADHESION_FIELDS = 5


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
def _listed(r, adhesion):
    """Whether radius r is one of the class radii after the fixed entries of adhesion (the
    radii of a packing are copies of its class radii, so equality is exact)."""
    k = ADHESION_FIELDS
    while k < adhesion.size and adhesion[k] != r:
        k += 1
    return k < adhesion.size


@kernel
def adhesion_coefficient(r_moving, support, radii, adhesion):
    """K for the moving sphere touching a support (sphere index >= 0, or a wall id < 0).

    adhesion = [mode, K, K_wall, beta, wall_flag, r_1, ...]: constant K and K_wall, or eq. (2)
    of the paper as K = min(1, F_ad / (m g)) (hamaker_force_ratio), for a wall only where
    wall_flag is set. A constant K with radii r_1, ... acts only between two spheres of those
    radii (size classes); any other sphere pair has K = 0.
    """
    if adhesion[0] == ADHESION_CONSTANT:
        if support < 0:
            return adhesion[2]
        if adhesion.size > ADHESION_FIELDS and not (
                _listed(r_moving, adhesion) and _listed(radii[support], adhesion)):
            return 0.0
        return adhesion[1]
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
