"""Exact radial, azimuthal and height porosity profiles of a bed in a cylindrical tube.

Every function takes plain arrays, ``centers`` (N, 3) and ``radii`` (N,), the tube's axis
``axis = (cx, cy)`` (vertical), its radius ``tube_radius`` and a height window ``z = (z0, z1)``;
any set of spheres is accepted (spheres outside the tube simply count where they are). The
areas, lengths and volumes are exact to rounding (``packbed.kernels.radial``); formulas and
checks are in docs/profiles.md, section "Radial profiles (tubes)".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from packbed.kernels import radial as _radial
from packbed.profiles import _spheres, fraction_diameter
from packbed.stats import Ensemble, Summary

RADIAL_KINDS = ("surface", "shell")


def _axis(axis) -> tuple[float, float]:
    a = np.asarray(axis, dtype=np.float64)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"axis must be two finite numbers (cx, cy), got {axis!r}")
    return float(a[0]), float(a[1])


def _tube_radius(tube_radius) -> float:
    t = float(tube_radius)
    if not np.isfinite(t) or t <= 0.0:
        raise ValueError(f"tube_radius must be finite and positive, got {tube_radius!r}")
    return t


def _range(value, name: str) -> tuple[float, float]:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (2,) or not np.all(np.isfinite(v)) or not v[0] < v[1]:
        raise ValueError(f"{name} must be two finite numbers (lo, hi) with lo < hi, got {value!r}")
    return float(v[0]), float(v[1])


def _radii_in_tube(values, tube_radius: float, name: str) -> np.ndarray:
    """Radii as a 1-d float array, each in [0, tube_radius]."""
    v = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a non-empty one-dimensional array of finite numbers")
    if np.any(v < 0.0) or np.any(v > tube_radius):
        raise ValueError(f"{name} must lie in [0, tube_radius = {tube_radius}], got "
                         f"[{v.min()}, {v.max()}]")
    return v


def _columns(centers, radii):
    c, r = _spheres(centers, radii)
    return (np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1]),
            np.ascontiguousarray(c[:, 2]), r)


def surface_porosity(centers, radii, rhos, *, axis, tube_radius, z) -> np.ndarray:
    """Porosity of the cylinder of each radius in ``rhos`` (coaxial, inside ``z``): 1 minus its
    area inside spheres over 2 pi rho (z1 - z0). At rho = 0 the surface shrinks to the axis, and
    the value is its limit, the porosity of the axis line (``azimuthal_porosity`` at rho = 0)."""
    cx, cy = _axis(axis)
    t = _tube_radius(tube_radius)
    z0, z1 = _range(z, "z")
    rho = _radii_in_tube(rhos, t, "rhos")
    x, y, zc, r = _columns(centers, radii)
    order = np.argsort(rho, kind="stable")
    ordered = np.ascontiguousarray(rho[order])
    solid = np.empty(rho.size)
    areas = _radial.cylinder_solid_areas(x, y, zc, r, cx, cy, ordered, z0, z1)
    with np.errstate(invalid="ignore", divide="ignore"):
        solid[order] = areas / (2.0 * np.pi * ordered * (z1 - z0))
    on_axis = rho == 0.0
    if np.any(on_axis):
        line = _radial.line_solid_lengths(x, y, zc, r, cx, cy, 0.0, np.zeros(1), z0, z1)
        solid[on_axis] = line[0] / (z1 - z0)
    return 1.0 - solid


def shell_porosity(centers, radii, edges, *, axis, tube_radius, z) -> np.ndarray:
    """Porosity of each coaxial shell edges[k] <= rho <= edges[k + 1] inside ``z`` (edges
    ascending in [0, tube_radius]): 1 minus the solid volume over the shell's volume."""
    cx, cy = _axis(axis)
    t = _tube_radius(tube_radius)
    z0, z1 = _range(z, "z")
    e = _radii_in_tube(edges, t, "edges")
    if e.size < 2 or np.any(np.diff(e) <= 0.0):
        raise ValueError("edges must be at least two strictly ascending radii")
    x, y, zc, r = _columns(centers, radii)
    return _shells(x, y, zc, r, cx, cy, e[:-1], e[1:], z0, z1)


def _shells(x, y, zc, r, cx, cy, lows, highs, z0, z1) -> np.ndarray:
    """Porosity of the shells [lows[k], highs[k]] (both ascending) inside [z0, z1]."""
    lows = np.ascontiguousarray(lows)
    highs = np.ascontiguousarray(highs)
    solid = _radial.shell_solid_volumes(x, y, zc, r, cx, cy, lows, highs, z0, z1)
    return 1.0 - solid / (np.pi * (highs * highs - lows * lows) * (z1 - z0))


@dataclass(frozen=True)
class RadialProfile:
    """Porosity against the distance from the tube wall, in absolute units and in diameters."""

    rho: np.ndarray
    distance: np.ndarray
    diameter: float
    porosity: np.ndarray

    @property
    def distance_d(self) -> np.ndarray:
        """Distance from the wall, R_t - rho, in diameters of the chosen size fraction."""
        return self.distance / self.diameter


def radial_profile(centers, radii, distances_d, *, axis, tube_radius, z, kind: str = "surface",
                   bin_width_d: float | None = None, fraction: int = 0,
                   diameter: float | None = None) -> RadialProfile:
    """Porosity at each distance from the wall (in diameters of size fraction ``fraction``,
    0 the largest, or in units of ``diameter`` if given: the sweep's largest diameter of the
    case, which a packing's own spheres need not reach), from 0 (the wall) to tube_radius / d
    (the axis).

    ``kind="surface"``: the coaxial cylinder at rho = R_t - distance (exact; 1 at the wall for
    spheres inside the tube). ``kind="shell"``: the shell of width ``bin_width_d`` centred on it,
    clipped to [0, R_t] and divided by its clipped volume.
    """
    if kind not in RADIAL_KINDS:
        raise ValueError(f"kind {kind!r} not in options: {', '.join(RADIAL_KINDS)}")
    t = _tube_radius(tube_radius)
    _, r = _spheres(centers, radii)
    if diameter is None:
        d = fraction_diameter(r, fraction)
    else:
        d = float(diameter)
        if not np.isfinite(d) or d <= 0.0:
            raise ValueError(f"diameter must be finite and positive, got {diameter!r}")
    dist = np.atleast_1d(np.asarray(distances_d, dtype=np.float64)) * d
    rho = _radii_in_tube(t - dist, t, "tube_radius - distances_d * d")
    if kind == "surface":
        if bin_width_d is not None:
            raise ValueError("bin_width_d is for kind='shell' only")
        eps = surface_porosity(centers, radii, rho, axis=axis, tube_radius=t, z=z)
    else:
        if bin_width_d is None or not np.isfinite(bin_width_d) or bin_width_d <= 0.0:
            raise ValueError(f"kind='shell' needs a finite positive bin_width_d, got "
                             f"{bin_width_d!r}")
        half = 0.5 * bin_width_d * d
        order = np.argsort(rho, kind="stable")
        x, y, zc, r = _columns(centers, radii)
        eps = np.empty(rho.size)
        eps[order] = _shells(x, y, zc, r, *_axis(axis), np.maximum(rho[order] - half, 0.0),
                             np.minimum(rho[order] + half, t), *_range(z, "z"))
    return RadialProfile(rho=rho, distance=t - rho, diameter=d, porosity=eps)


def _one_radius(rho, axis, tube_radius, z) -> tuple[float, float, float, float, float]:
    """(cx, cy, rho, z0, z1) of a measurement on one coaxial radius, validated."""
    cx, cy = _axis(axis)
    t = _tube_radius(tube_radius)
    z0, z1 = _range(z, "z")
    if np.ndim(rho) != 0:
        raise ValueError(f"rho must be one radius, got {rho!r}")
    return cx, cy, float(_radii_in_tube(rho, t, "rho")[0]), z0, z1


def azimuthal_porosity(centers, radii, phis, *, rho, axis, tube_radius, z) -> np.ndarray:
    """Porosity of the vertical segment at radius ``rho`` and each angle in ``phis`` (radians
    from the +x direction about the axis) inside ``z``: the clipped chords of the spheres it
    crosses over z1 - z0. Its mean over the full circle is ``surface_porosity`` at rho."""
    cx, cy, p, z0, z1 = _one_radius(rho, axis, tube_radius, z)
    phi = np.atleast_1d(np.asarray(phis, dtype=np.float64))
    if phi.ndim != 1 or not np.all(np.isfinite(phi)):
        raise ValueError("phis must be a one-dimensional array of finite angles")
    x, y, zc, r = _columns(centers, radii)
    return 1.0 - _radial.line_solid_lengths(x, y, zc, r, cx, cy, p,
                                            np.ascontiguousarray(phi), z0, z1) / (z1 - z0)


def sector_porosity(centers, radii, edges, *, rho, axis, tube_radius, z) -> np.ndarray:
    """Porosity of the cylinder of radius ``rho`` > 0 in each angular sector edges[k] <= phi <=
    edges[k + 1] (radians from +x, ascending, spanning at most 2 pi) inside ``z``: exact, and
    over sectors that cover the circle their mean is ``surface_porosity`` at rho."""
    cx, cy, p, z0, z1 = _one_radius(rho, axis, tube_radius, z)
    if p == 0.0:
        raise ValueError("rho must be positive for sectors (at rho = 0 use surface_porosity)")
    e = np.atleast_1d(np.asarray(edges, dtype=np.float64))
    if (e.ndim != 1 or e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0.0)
            or e[-1] - e[0] > 2.0 * np.pi):
        raise ValueError("edges must be at least two strictly ascending finite angles spanning "
                         "at most 2 pi")
    x, y, zc, r = _columns(centers, radii)
    solid = _radial.sector_solid_areas(x, y, zc, r, cx, cy, p, np.ascontiguousarray(e), z0, z1)
    return 1.0 - solid / (p * np.diff(e) * (z1 - z0))


def height_porosity(centers, radii, heights, *, axis, tube_radius, rho=None) -> np.ndarray:
    """Porosity of the tube's cross-section z = const at each of ``heights``: inside the disc
    of radius tube_radius, or the annulus ``rho = (rho0, rho1)`` (to leave out the wall layers);
    1 minus the area of the sphere sections (lens areas) over the annulus area."""
    cx, cy = _axis(axis)
    t = _tube_radius(tube_radius)
    rho0, rho1 = (0.0, t) if rho is None else _range(rho, "rho")
    _radii_in_tube([rho0, rho1], t, "rho")
    h = np.atleast_1d(np.asarray(heights, dtype=np.float64))
    if h.ndim != 1 or not np.all(np.isfinite(h)):
        raise ValueError("heights must be a one-dimensional array of finite numbers")
    x, y, zc, r = _columns(centers, radii)
    order = np.argsort(h, kind="stable")
    out = np.empty(h.size)
    out[order] = _radial.disc_solid_areas(x, y, zc, r, cx, cy, np.ascontiguousarray(h[order]),
                                          rho0, rho1)
    return 1.0 - out / (np.pi * (rho1 * rho1 - rho0 * rho0))


def radial_ensemble(beds: Mapping[int, tuple], distances_d, *, axis, tube_radius, z,
                    kind: str = "surface", bin_width_d: float | None = None,
                    fraction: int = 0) -> Summary:
    """Ensemble mean, standard error and count of ``radial_profile`` over independent beds,
    ``beds`` mapping a sample id to (centers, radii); statistics in sample-id order."""
    ensemble = Ensemble()
    for sample_id, (centers, radii) in beds.items():
        profile = radial_profile(centers, radii, distances_d, axis=axis, tube_radius=tube_radius,
                                 z=z, kind=kind, bin_width_d=bin_width_d, fraction=fraction)
        ensemble.add(sample_id, profile.porosity)
    if not len(ensemble):
        raise ValueError("no beds given")
    return ensemble.summary()
