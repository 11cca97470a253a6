"""Published porosity correlations to compare simulated beds with.

Mueller's correlation (G. E. Mueller, "Radial void fraction distributions in randomly packed
fixed beds of uniformly sized spheres in cylindrical containers", Powder Technol. 72 (1992) 269)
for dense poured beds, and the Bessel function J0 it needs (numpy has none and scipy is not a
dependency). The porosity of a mixture of sphere sizes by the linear packing model (A. B. Yu and
N. Standish, Ind. Eng. Chem. Res. 30 (1991) 1372, with the interaction functions of A. B. Yu,
R. P. Zou and N. Standish, Ind. Eng. Chem. Res. 35 (1996) 3730) and its ideal limit of
infinitely different sizes (C. C. Furnas, Ind. Eng. Chem. 23 (1931) 1052; Westman & Hugill).
"""

from __future__ import annotations

import numpy as np

# Trapezoid points on [0, 2 pi) for J0 below the asymptotic range: the rule's error is
# 2 J_N(x), under 1e-17 for N = 64 and |x| <= 25.
_J0_TRAPEZOID_POINTS = 64
# Above this |x| the Hankel expansion, truncated after _J0_ASYMPTOTIC_TERMS, is used; its
# smallest term there is ~1e-20.
_J0_ASYMPTOTIC_FROM = 25.0
_J0_ASYMPTOTIC_TERMS = 30

# Mueller (1992): a, b and the bulk porosity as c0 - c1 / (D/d).
_MUELLER_A = (7.45, 11.25)
_MUELLER_B = (0.315, 0.725)
_MUELLER_BULK = (0.365, -0.220)

# Yu, Zou & Standish (1996): the interaction functions of the linear packing model,
# f(r) = (1 - r)^F0 + F1 r (1 - r)^F2 and g(r) = (1 - r)^G0 + G1 r (1 - r)^G2, r = d_small/d_large.
_YZS_F = (3.3, 2.8, 2.7)
_YZS_G = (2.0, 0.4, 3.7)


def _j0_trapezoid(x: np.ndarray) -> np.ndarray:
    """J0(x) = (1/2 pi) * integral of cos(x cos t) over a period, by the trapezoid rule.

    The integrand is periodic and entire, so the rule converges geometrically: with N points
    the error is 2 J_N(x) (DLMF 10.9.1; Trefethen & Weideman, SIAM Rev. 56 (2014) 385).
    """
    t = 2.0 * np.pi * np.arange(_J0_TRAPEZOID_POINTS) / _J0_TRAPEZOID_POINTS
    return np.mean(np.cos(np.multiply.outer(x, np.cos(t))), axis=-1)


def _j0_asymptotic(x: np.ndarray) -> np.ndarray:
    """Hankel's expansion for large x (DLMF 10.17.3 with nu = 0; Abramowitz & Stegun 9.2.5).

    J0(x) ~ sqrt(2 / (pi x)) (P cos w - Q sin w), w = x - pi/4, P and Q the even and odd parts of
    sum_k (-1)^k a_k / x^k with a_k = a_{k-1} (-(2k - 1)^2) / (8 k), a_0 = 1.
    """
    p = np.zeros_like(x)
    q = np.zeros_like(x)
    term = np.ones_like(x)
    for k in range(_J0_ASYMPTOTIC_TERMS):
        if k:
            term = term * (-((2 * k - 1) ** 2)) / (8.0 * k * x)
        # (-1)^(k//2) for the even terms of P and odd terms of Q
        sign = -1.0 if (k // 2) % 2 else 1.0
        if k % 2:
            q += sign * term
        else:
            p += sign * term
    w = x - 0.25 * np.pi
    return np.sqrt(2.0 / (np.pi * x)) * (p * np.cos(w) - q * np.sin(w))


def j0(x):
    """Bessel function of the first kind of order zero, accurate to ~1e-15 absolute.

    Trapezoid rule on the integral representation for |x| <= 25, Hankel's asymptotic expansion
    beyond. Accepts scalars or arrays; returns the same kind.
    """
    arr = np.abs(np.asarray(x, dtype=np.float64))
    out = np.empty_like(arr)
    small = arr <= _J0_ASYMPTOTIC_FROM
    out[small] = _j0_trapezoid(arr[small])
    out[~small] = _j0_asymptotic(arr[~small])
    return float(out) if out.ndim == 0 else out


def mueller_parameters(aspect: float = np.inf) -> tuple[float, float, float]:
    """(a, b, eps_b) of Mueller's correlation for a cylinder of D/d = ``aspect`` (inf: flat wall).

    a = 7.45 - 11.25/(D/d), b = 0.315 - 0.725/(D/d), eps_b = 0.365 + 0.220/(D/d). The damping b
    must be positive, so D/d > 2.3; the anchors check the correlation for D/d >= 13.
    """
    aspect = float(aspect)
    minimum = _MUELLER_B[1] / _MUELLER_B[0]
    if not aspect > minimum:
        raise ValueError(f"aspect D/d must exceed {minimum:.3f} (positive damping), got {aspect}")
    inv = 1.0 / aspect
    a = _MUELLER_A[0] - _MUELLER_A[1] * inv
    b = _MUELLER_B[0] - _MUELLER_B[1] * inv
    bulk = _MUELLER_BULK[0] - _MUELLER_BULK[1] * inv
    return a, b, bulk


def mueller_porosity(s, aspect: float = np.inf, *, bulk: float | None = None):
    """Mueller's eps(s) = eps_b + (1 - eps_b) J0(a s) exp(-b s), s = distance from the wall / d.

    ``aspect`` is D/d of the cylinder (inf: the flat-wall limit). With ``bulk`` the correlation's
    eps_b is replaced by it (a simulated bulk porosity) and the amplitude becomes (1 - bulk), so
    eps(0) = 1 still; a and b are kept.
    """
    dist = np.asarray(s, dtype=np.float64)
    if np.any(dist < 0.0) or not np.all(np.isfinite(dist)):
        raise ValueError("distances from the wall must be finite and non-negative")
    a, b, eps_b = mueller_parameters(aspect)
    if bulk is not None:
        if not 0.0 <= bulk < 1.0:
            raise ValueError(f"bulk porosity must lie in [0, 1), got {bulk}")
        eps_b = float(bulk)
    out = eps_b + (1.0 - eps_b) * np.asarray(j0(a * dist)) * np.exp(-b * dist)
    return float(out) if out.ndim == 0 else out


def _interaction(r: float, exponents: tuple[float, float, float]) -> float:
    a, b, c = exponents
    return (1.0 - r) ** a + b * r * (1.0 - r) ** c


def mixture_porosity(diameters, fractions, mono_porosity: float, *, ideal: bool = False
                     ) -> float:
    """Porosity of a random packing of spheres of the given diameters (any length unit) in the
    given solid volume fractions, each size alone packing at ``mono_porosity``.

    Linear packing model: with specific volumes V = 1/(1 - porosity), the mixture's V is the
    largest over the sizes i of
    V_i = sum_{d_j > d_i} [V0 - (V0 - 1) g(d_i/d_j)] X_j + V0 X_i
          + sum_{d_j < d_i} V0 [1 - f(d_j/d_i)] X_j
    (size i's bed, with the coarser spheres embedded in it and the finer in its voids), f and g
    those of Yu, Zou & Standish (1996). ``ideal``: f = g = 1 for every pair of distinct sizes,
    Furnas' limit of infinitely different sizes (fines fill the voids of the coarser exactly,
    the coarser displace only their solid volume), the lowest porosity any such mixture reaches.
    """
    d = np.asarray(diameters, dtype=np.float64)
    x = np.asarray(fractions, dtype=np.float64)
    if d.ndim != 1 or d.shape != x.shape or d.size == 0:
        raise ValueError("diameters and fractions must be 1-d arrays of the same length")
    if not (np.all(np.isfinite(d)) and np.all(d > 0.0)):
        raise ValueError("diameters must be finite and positive")
    if np.any(x < 0.0) or not abs(x.sum() - 1.0) < 1e-9:
        raise ValueError(f"fractions must be >= 0 and sum to 1, got {x.tolist()}")
    if not 0.0 < mono_porosity < 1.0:
        raise ValueError(f"mono_porosity must lie in (0, 1), got {mono_porosity}")
    v0 = 1.0 / (1.0 - mono_porosity)
    largest = 0.0
    for i in range(d.size):
        v = v0 * x[i]
        for j in range(d.size):
            if d[j] > d[i]:
                g = 1.0 if ideal else _interaction(d[i] / d[j], _YZS_G)
                v += (v0 - (v0 - 1.0) * g) * x[j]
            elif d[j] < d[i]:
                f = 1.0 if ideal else _interaction(d[j] / d[i], _YZS_F)
                v += v0 * (1.0 - f) * x[j]
            elif j != i:
                v += v0 * x[j]  # the same size given twice packs as one
        largest = max(largest, v)
    return 1.0 - 1.0 / largest
