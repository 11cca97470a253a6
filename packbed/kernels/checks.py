"""Independent geometric checks of a finished packing (no code shared with the engine's search)."""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def worst_overlaps(centers, radii, order, tol):
    """Pairs that overlap by more than tol times the smaller radius, by sweep and prune along x.

    order sorts the spheres by x - r. Returns (count of such pairs, worst relative overlap,
    i, j of the worst pair).
    """
    n = radii.size
    count = 0
    worst = 0.0
    wi = -1
    wj = -1
    for a in range(n):
        i = order[a]
        right = centers[i, 0] + radii[i]
        for b in range(a + 1, n):
            j = order[b]
            if centers[j, 0] - radii[j] > right:
                break
            dx = centers[i, 0] - centers[j, 0]
            dy = centers[i, 1] - centers[j, 1]
            rr = radii[i] + radii[j]
            if abs(dy) >= rr:
                continue
            dz = centers[i, 2] - centers[j, 2]
            if abs(dz) >= rr:
                continue
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            overlap = (rr - d) / min(radii[i], radii[j])
            if overlap > tol:
                count += 1
            if overlap > worst:
                worst = overlap
                wi = i
                wj = j
    return count, worst, wi, wj


@njit(cache=True)
def contact_pairs(centers, radii, order, tol, out_i, out_j):
    """Pairs whose gap is at most tol times the smaller radius; fills out_i/out_j, returns count.

    Stops filling (but keeps counting) when the output arrays are full.
    """
    n = radii.size
    count = 0
    for a in range(n):
        i = order[a]
        right = centers[i, 0] + radii[i] * (1.0 + tol)
        for b in range(a + 1, n):
            j = order[b]
            if centers[j, 0] - radii[j] > right:
                break
            rr = radii[i] + radii[j]
            dx = centers[i, 0] - centers[j, 0]
            dy = centers[i, 1] - centers[j, 1]
            dz = centers[i, 2] - centers[j, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d - rr <= tol * min(radii[i], radii[j]):
                if count < out_i.size:
                    out_i[count] = i
                    out_j[count] = j
                count += 1
    return count


def sweep_order(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Order of the spheres by their lower x bound, as the sweep kernels need."""
    return np.argsort(centers[:, 0] - radii, kind="stable")
