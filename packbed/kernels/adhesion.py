"""Adhesion: the coefficient K of a contact (eq. 2 of the paper) and the sticking test (eq. 3).

One definition of each formula, used by the deposition kernel and, called from Python, by
packbed.packing.HamakerAdhesion and the sweep's report of the derived K per size pair.
"""

import math

from packbed.kernels.jit import inlined, kernel

# Adhesion modes: the first entry of the adhesion array [mode, K, K_wall, beta, wall_flag,
# r_lo, r_hi]; a constant K that acts only between some consecutive size classes gives the
# range of their radii [r_lo, r_hi] after the ADHESION_FIELDS fixed entries.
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


@inlined
def adhesion_coefficient(r_moving, support, radii, adhesion):
    """K for the moving sphere touching a support (sphere index >= 0, or a wall id < 0).

    adhesion = [mode, K, K_wall, beta, wall_flag, r_lo, r_hi]: constant K and K_wall, or eq. (2)
    of the paper as K = min(1, F_ad / (m g)) (hamaker_force_ratio), for a wall only where
    wall_flag is set. A constant K with r_lo, r_hi acts only between two spheres whose radii
    both lie in [r_lo, r_hi] (consecutive size classes); any other sphere pair has K = 0. One
    way out, no loop and no call taking an array: the kernel inlines into the per-sphere loop
    without reference counts (docs/performance.md).
    """
    if adhesion[0] == ADHESION_CONSTANT:
        if support < 0:
            k = adhesion[2]
        else:
            k = adhesion[1]
            if adhesion.size > ADHESION_FIELDS:
                lo, hi = adhesion[ADHESION_FIELDS], adhesion[ADHESION_FIELDS + 1]
                r_support = radii[support]
                if r_moving < lo or r_moving > hi or r_support < lo or r_support > hi:
                    k = 0.0
    elif support < 0:
        k = 0.0
        if adhesion[4] != 0.0:
            k = min(1.0, hamaker_force_ratio(adhesion[3], r_moving, math.inf))
    else:
        k = min(1.0, hamaker_force_ratio(adhesion[3], r_moving, radii[support]))
    return k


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
