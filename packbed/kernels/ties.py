"""Decisions the support problem leaves open: the way out of an unstable equilibrium (one that
leaves every unloaded contact), a released support that the new arc would run straight back
into, and the mask of the motions found blocked at the current point.
"""

import math

from packbed.kernels.arcs import sphere_arc_coefficients
from packbed.kernels.container import NO_SUPPORT, row_reenters
from packbed.kernels.container import wall_index as _wall_index
from packbed.kernels.geometry import SEPARATION_TOL, TWO_PI, subset_bit
from packbed.kernels.jit import inlined
from packbed.kernels.search import RELEASE_SKIP


@inlined
def tie_direction(m, ux, uy, uz, ax, ay, az, tx, ty, tz, draw):
    """Direction (vx, vy, vz, decided) out of an unstable equilibrium (gravity balanced by one or
    two supports), for the arc of unit start vector u (and groove axis a when m = 2).

    On the top of a support (m = 1) or of a groove circle (m = 2) the sphere leaves towards the
    contacts that carry no load (t: the sum of their normals; e.g. a wall whose plane holds all
    three centres), as the least perturbation would make it. When t does not decide (decided is
    False) the direction comes from draw, a uniform random number in [0, 1): the caller draws it
    only then, so the random stream is the same as if it were drawn here.
    """
    if m == 1:
        dot = tx * ux + ty * uy + tz * uz
        tx -= dot * ux
        ty -= dot * uy
        tz -= dot * uz
        norm = math.sqrt(tx * tx + ty * ty + tz * tz)
        decided = norm > 1e-9
        if not decided:
            phi = TWO_PI * draw
            tx, ty, tz = math.cos(phi), math.sin(phi), 0.0
            dot = tx * ux + ty * uy
            tx -= dot * ux
            ty -= dot * uy
            tz -= dot * uz
            norm = math.sqrt(tx * tx + ty * ty + tz * tz)
        vx, vy, vz = tx / norm, ty / norm, tz / norm
    else:
        # Groove: the tangent is axis x u, up to sign.
        wx = ay * uz - az * uy
        wy = az * ux - ax * uz
        wz = ax * uy - ay * ux
        proj = tx * wx + ty * wy + tz * wz
        decided = abs(proj) > 1e-9
        sign = 1.0
        if not decided:
            if draw < 0.5:
                sign = -1.0
        elif proj < 0.0:
            sign = -1.0
        vx, vy, vz = sign * wx, sign * wy, sign * wz
    return vx, vy, vz, decided


@inlined
def tangent_candidate(m, ux, uy, uz, vx, vy, vz, aix, aiy, aiz, ajx, ajy, ajz, own):
    """A unit direction (and whether it is defined) that leaves an apex: in a groove (m = 2) v
    itself, the way along it; on one support a direction of the tangent plane normal to u, the
    projection of a_i (own) or else that of equal rates of a_i and a_j (normal to u and to
    a_i - a_j)."""
    if m == 2:
        return vx, vy, vz, True
    if own:
        dot = aix * ux + aiy * uy + aiz * uz
        wx, wy, wz = aix - dot * ux, aiy - dot * uy, aiz - dot * uz
    else:
        ex, ey, ez = aix - ajx, aiy - ajy, aiz - ajz
        wx, wy, wz = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
    norm = math.sqrt(wx * wx + wy * wy + wz * wz)
    if norm <= 1e-9:
        return 0.0, 0.0, 0.0, False
    return wx / norm, wy / norm, wz / norm, True


@inlined
def leaving_direction(m, ux, uy, uz, vx, vy, vz, normals, n):
    """The way out of an unstable equilibrium, corrected so that it leaves the unloaded contacts.

    v comes from tie_direction (towards the sum of the unloaded contacts' normals, or random).
    That sum need not leave each of them: on the apex of a fine on the floor by a wall, a fine
    that also touches the wall and a third sphere is sent along the wall's normal plus the
    sphere's, which runs into the sphere; the arc then meets it at s = 0, the sphere is back
    at the same point with the same contacts, and the same direction is taken without end.
    When v enters one of them (a rate n_k . v below -SEPARATION_TOL; normals[:n] are those of
    the unloaded contacts, pointing to the moving centre), the direction is the one whose
    smallest rate is largest: on one support (m = 1) among the directions of the tangent plane
    (normal to u) that maximise it, each contact's own projected normal or one of equal rates
    of two contacts, each way; in a groove (m = 2) the other way along it. If none leaves them
    all it is still the best of these. Otherwise v is returned unchanged.
    """
    worst = math.inf
    for k in range(n):
        worst = min(worst, normals[k, 0] * vx + normals[k, 1] * vy + normals[k, 2] * vz)
    bx, by, bz = vx, vy, vz
    if worst < -SEPARATION_TOL:
        # The candidates, each way: (i, j), j >= i, on one support; v in a groove. One flat
        # loop, with the groove's case in tangent_candidate: a deeper nest, or a branch that
        # stops using normals early, defeats numba's pruning of its reference counts.
        n_candidates = 2 if m == 2 else 2 * n * n
        for c in range(n_candidates):
            i = c // (2 * n)
            j = (c // 2) % n
            sign = 1.0 - 2.0 * (c % 2)
            wx, wy, wz, defined = tangent_candidate(
                m, ux, uy, uz, vx, vy, vz, normals[i, 0], normals[i, 1], normals[i, 2],
                normals[j, 0], normals[j, 1], normals[j, 2], i == j
            )
            wx, wy, wz = sign * wx, sign * wy, sign * wz
            rate = math.inf
            for k in range(n):
                rate = min(rate, normals[k, 0] * wx + normals[k, 1] * wy + normals[k, 2] * wz)
            if defined and j >= i and rate > worst:
                worst = rate
                bx, by, bz = wx, wy, wz
    return bx, by, bz


@inlined
def blocking_release(
    qx, qy, qz, rho, ux, uy, uz, vx, vy, vz, r, released, n_released, centers, radii, wall_normals,
    wall_offsets
):
    """A support released at this point that the new arc runs straight back into, or NO_SUPPORT.

    The support problem is first order: a released support that the motion leaves at a rate
    within the separation tolerance (it grazes it) is still entered at second order when the arc
    curves towards it (h''(0) < 0) and the gap's next zero comes within RELEASE_SKIP, where the
    event search takes it for the release point itself: such an arc must not be taken.
    h(s) = D + A cos s + B sin s is the gap along the arc, about 0 at s = 0. One way out (the
    first such support, in the order of released).
    """
    blocker = NO_SUPPORT
    for k in range(n_released):
        cid = released[k]
        if blocker != NO_SUPPORT:
            reenters = False
        elif cid >= 0:
            rr = r + radii[cid]
            D, A, B = sphere_arc_coefficients(
                qx, qy, qz, rho, ux, uy, uz, vx, vy, vz,
                centers[cid, 0], centers[cid, 1], centers[cid, 2], rr
            )
            reenters = (
                abs(D + A) <= 1e-9 * rr * rr and A > 0.0 and 2.0 * math.atan2(B, A) < RELEASE_SKIP
            )
        else:
            w = _wall_index(cid)
            reenters = row_reenters(
                wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2], wall_offsets[w], qx,
                qy, qz, rho, ux, uy, uz, vx, vy, vz, r, RELEASE_SKIP
            )
        if reenters:
            blocker = cid
    return blocker


@inlined
def forbidden_mask(blocked, n_blocked, contacts, n_contacts):
    """solve_supports' mask of the blocked subsets (pairs of contact ids) among the contacts."""
    mask = 0
    for f in range(n_blocked):
        ia = -1
        ib = -1
        for a in range(n_contacts):
            if contacts[a] == blocked[f, 0]:
                ia = a
            elif contacts[a] == blocked[f, 1]:
                ib = a
        if ia < 0:
            continue
        if blocked[f, 1] == NO_SUPPORT:
            mask |= subset_bit(ia, -1)
        elif ib >= 0:
            mask |= subset_bit(min(ia, ib), max(ia, ib))
    return mask
