"""Plastic impact: the velocity after touching one or several contacts at once.

The paper removes the normal velocity at a collision, v' = v - n (v . n). With several contacts
at one point that rule is ambiguous (applied one after the other it depends on the order and may
leave the sphere pushing into a contact already treated), so the velocity is projected onto the
cone of admissible velocities, {v' : n_k . v' >= 0 for every contact k}: v' minimises |v' - v|^2
there. By the optimality conditions v' = v + sum_k lambda_k n_k with impulses lambda_k >= 0,
n_k . v' >= 0, and lambda_k (n_k . v') = 0: a tiny complementarity problem, solved exactly by
enumerating the active sets of at most three contacts (in three dimensions three independent
normals already force v' = 0). For one closing contact it is v - n (v . n).
"""

import math

from packbed.kernels.geometry import GRAM_TOL
from packbed.kernels.jit import kernel

# An impulse or separation rate below -IMPACT_TOL |v| counts as violating the conditions.
IMPACT_TOL = 1e-12


@kernel
def _worst_rate(n, count, wx, wy, wz, skip0, skip1, skip2):
    """Smallest n_k . w over the contacts not in the active set (inf if none)."""
    worst = math.inf
    for k in range(count):
        if k != skip0 and k != skip1 and k != skip2:
            worst = min(worst, n[k, 0] * wx + n[k, 1] * wy + n[k, 2] * wz)
    return worst


@kernel
def project_velocity(n, count, vx, vy, vz):
    """Velocity (wx, wy, wz, active) after a plastic impact on the unit normals n[:count].

    n[k] points from contact k towards the moving centre (count <= geometry.MAX_CONTACTS). w is
    the projection of v onto {w : n_k . w >= 0}; active is the bit mask of the contacts with a
    positive impulse. Subsets are tried by size (none, one, two, three contacts); the solution is
    unique, so the first subset that satisfies the conditions within IMPACT_TOL |v| is it. If
    rounding lets none pass, the least violating candidate is returned.
    """
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    tol = IMPACT_TOL * speed
    # One way out (no early return): numba can then prune the reference counts of n on the
    # per-event path (docs/architecture.md). best is the least violation met so far.
    # No contact active: v itself.
    best = _worst_rate(n, count, vx, vy, vz, -1, -1, -1)
    bx, by, bz, b_mask = vx, vy, vz, 0
    found = best >= -tol
    # One contact: v - n (v . n), for a closing contact.
    for i in range(count):
        rate = n[i, 0] * vx + n[i, 1] * vy + n[i, 2] * vz
        if found or rate >= 0.0:
            continue
        wx, wy, wz = vx - rate * n[i, 0], vy - rate * n[i, 1], vz - rate * n[i, 2]
        worst = _worst_rate(n, count, wx, wy, wz, i, -1, -1)
        found = worst >= -tol
        if found or worst > best:
            best, bx, by, bz, b_mask = worst, wx, wy, wz, 1 << i
    # Two contacts: w = v + li n_i + lj n_j with n_i . w = n_j . w = 0 (the line of their
    # groove's axis).
    for i in range(count):
        for j in range(i + 1, count):
            c = n[i, 0] * n[j, 0] + n[i, 1] * n[j, 1] + n[i, 2] * n[j, 2]
            det = 1.0 - c * c
            if found or det < GRAM_TOL:
                continue
            ri = n[i, 0] * vx + n[i, 1] * vy + n[i, 2] * vz
            rj = n[j, 0] * vx + n[j, 1] * vy + n[j, 2] * vz
            li = (-ri + c * rj) / det
            lj = (-rj + c * ri) / det
            if li < -tol or lj < -tol:
                continue
            wx = vx + li * n[i, 0] + lj * n[j, 0]
            wy = vy + li * n[i, 1] + lj * n[j, 1]
            wz = vz + li * n[i, 2] + lj * n[j, 2]
            worst = _worst_rate(n, count, wx, wy, wz, i, j, -1)
            found = worst >= -tol
            if found or worst > best:
                best, bx, by, bz, b_mask = worst, wx, wy, wz, (1 << i) | (1 << j)
    # Three independent contacts: w = 0, impulses from v + N lambda = 0 (Cramer's rule).
    for i in range(count):
        for j in range(i + 1, count):
            for k in range(j + 1, count):
                ax, ay, az = n[i, 0], n[i, 1], n[i, 2]
                qx, qy, qz = n[j, 0], n[j, 1], n[j, 2]
                cx, cy, cz = n[k, 0], n[k, 1], n[k, 2]
                det = ax * (qy * cz - qz * cy) - qx * (ay * cz - az * cy) + cx * (
                    ay * qz - az * qy
                )
                if found or abs(det) < GRAM_TOL:
                    continue
                # Solve li a + lj q + lk c = -v.
                rx, ry, rz = -vx, -vy, -vz
                li = (rx * (qy * cz - qz * cy) - qx * (ry * cz - rz * cy) + cx * (
                    ry * qz - rz * qy)) / det
                lj = (ax * (ry * cz - rz * cy) - rx * (ay * cz - az * cy) + cx * (
                    ay * rz - az * ry)) / det
                lk = (ax * (qy * rz - qz * ry) - qx * (ay * rz - az * ry) + rx * (
                    ay * qz - az * qy)) / det
                worst = min(li, lj, lk)
                found = worst >= -tol
                if found or worst > best:
                    best, bx, by, bz = worst, 0.0, 0.0, 0.0
                    b_mask = (1 << i) | (1 << j) | (1 << k)
    return bx, by, bz, b_mask
