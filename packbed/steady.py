"""The measuring window of an ensemble: figures per height band, the steady range, drift checks.

Each packing is analysed once, band by band: the bed between the floor margin and the container
height is cut into horizontal bands about one largest diameter thick, and every figure that the
window averages (the x profile, the core's solid volume per size class, coordination sums, wall
contacts) is stored per band. Sums over bands are exact, so the figures of any window made of
whole bands follow from these arrays alone. The window is then chosen from the ensemble (all
packings of a case, after they are gathered), which makes it independent of the number of ranks,
of the order of completion and of interruptions. The rule is in docs/profiles.md ("The measuring
window").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from packbed.container import BOX_WALLS
from packbed.kernels import bands as _bands
from packbed.profiles import (
    AXES,
    Window,
    band_solid_volumes,
    porosity_profile,
    subset_order,
    wall_contacts,
)
from packbed.stats import summarize

# A band departs from the plateau, and a drift or a change of composition is significant, when
# it exceeds this many standard errors (about one chance in 740 per side for a normal variable);
# with an SE estimated from few packings the threshold is the Student t quantile of the same
# tail probability (critical_value).
DEPARTURE_SE = 3.0
# Two neighbouring bands that depart the same way by this many SE each also end the steady range
# (a ramp, as the loose top is, rarely has one band beyond DEPARTURE_SE before it is far gone).
RAMP_SE = 2.0
# Fewest candidate bands (one largest diameter each) for a steady range to be looked for.
MIN_CANDIDATE_BANDS = 3


def critical_value(dof, sigmas: float = DEPARTURE_SE) -> float:
    """Student's t quantile for the one-sided tail beyond ``sigmas`` normal standard deviations
    (Phi(3) = 0.99865) with dof degrees of freedom: exact for 1 and 2, Abramowitz & Stegun
    26.7.5 (to 1/dof^4) beyond (2 % low at 3 degrees of freedom, 1e-4 at 10); ``sigmas`` itself
    for infinitely many."""
    if not dof >= 1:
        raise ValueError(f"dof must be at least 1, got {dof}")
    p = 0.5 * (1.0 + math.erf(sigmas / math.sqrt(2.0)))
    if dof == 1:
        return math.tan(math.pi * (p - 0.5))
    if dof == 2:
        return (2.0 * p - 1.0) / math.sqrt(2.0 * p * (1.0 - p))
    x = sigmas
    g1 = (x**3 + x) / 4.0
    g2 = (5 * x**5 + 16 * x**3 + 3 * x) / 96.0
    g3 = (3 * x**7 + 19 * x**5 + 17 * x**3 - 15 * x) / 384.0
    g4 = (79 * x**9 + 776 * x**7 + 1482 * x**5 - 1920 * x**3 - 945 * x) / 92160.0
    return x + g1 / dof + g2 / dof**2 + g3 / dof**3 + g4 / dof**4


def band_edges(z0: float, z1: float, width: float) -> np.ndarray:
    """Edges of the bands from z0 to z1: the whole number of bands nearest to width each."""
    if not z1 > z0:
        raise ValueError(f"band range [{z0}, {z1}] must have z0 < z1")
    n = max(1, round((z1 - z0) / width))
    return np.linspace(z0, z1, n + 1)


def _in_band(lo: np.ndarray, hi: np.ndarray, z0: float, z1: float) -> np.ndarray:
    return (hi > z0) & (lo < z1)


def band_figures(centers, radii, box, edges, rect, core, positions, *, kind: str = "plane",
                 bin_width: float | None = None, size_class=None, n_classes: int = 1,
                 coordination=None, z_order=None) -> dict[str, np.ndarray]:
    """Per band k (z from edges[k] to edges[k + 1]) of one packing:

    - ``porosity_bands`` (n_bands, n_points): the x profile over the rectangle rect's y range
      and the band (``porosity_profile`` with that window, kind and bin_width);
    - ``solid_volume_bands`` (n_bands, n_classes): solid volume of each size class inside the
      core's x-y rectangle and the band;
    - ``coordination_bands`` (n_bands, 2): the sum of the coordination numbers ``coordination``
      of the spheres whose centre lies in rect and the band (lower edge included), and their
      number;
    - ``wall_contacts_bands`` (n_bands, 4): spheres touching each side wall (BOX_WALLS) whose
      contact point lies in the wall's face of rect and the band.

    rect and core are ((x0, x1), (y0, y1)); z_order is profiles.axis_order(centers, "z"), if
    at hand.
    """
    c = np.asarray(centers, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    edges = np.asarray(edges, dtype=np.float64)
    n_bands = edges.size - 1
    classes = np.zeros(r.size, dtype=np.int64) if size_class is None else np.asarray(size_class)
    positions = np.asarray(positions, dtype=np.float64)
    volume = np.zeros((n_bands, n_classes))
    coord = np.zeros((n_bands, 2))  # stays 0 without coordination numbers
    walls = np.zeros((n_bands, len(BOX_WALLS)))
    (x0, x1), (y0, y1) = rect
    core_xy = np.asarray(core, dtype=np.float64)
    touching = wall_contacts(c, r, box)
    band_of = np.searchsorted(edges, c[:, 2], side="right") - 1
    in_rect = (c[:, 0] >= x0) & (c[:, 0] <= x1) & (c[:, 1] >= y0) & (c[:, 1] <= y1)
    plane = kind == "plane"
    if plane:
        if bin_width is not None:
            raise ValueError("bin_width applies to kind='slab' only")
        if np.any(np.diff(positions) < 0.0):
            raise ValueError("positions must be in ascending order")
        # One (n_bands, n_points) array, turned into porosity in place: for fine spheres in a
        # tall container the bands times the points are the analysis's largest array.
        porosity = np.zeros((n_bands, positions.size))
        _bands.band_plane_areas(c[:, 0], c[:, 1], c[:, 2], r, positions, float(y0), float(y1),
                                edges, porosity)
        porosity /= ((y1 - y0) * np.diff(edges))[:, None]
        np.subtract(1.0, porosity, out=porosity)
    else:
        porosity = np.ones((n_bands, positions.size))
        for k in range(n_bands):
            z0, z1 = float(edges[k]), float(edges[k + 1])
            cut = _in_band(c[:, 2] - r, c[:, 2] + r, z0, z1)
            if np.any(cut):
                porosity[k] = porosity_profile(c[cut], r[cut], box, positions, axis="x",
                                               window=Window(y0=y0, y1=y1, z0=z0, z1=z1),
                                               kind=kind, bin_width=bin_width)
    for j in range(n_classes):
        mine = classes == j
        if np.any(mine):
            order = None if z_order is None else subset_order(z_order, mine)
            volume[:, j] = band_solid_volumes(c[mine], r[mine], edges, core_xy, order=order)
    # Centres counted in the band that holds them, lower edge included.
    counted = (band_of >= 0) & (band_of < n_bands)
    if coordination is not None:
        centred = in_rect & counted
        coord[:, 0] = np.bincount(band_of[centred], weights=coordination[centred],
                                  minlength=n_bands)
        coord[:, 1] = np.bincount(band_of[centred], minlength=n_bands)
    for w, wall in enumerate(BOX_WALLS):
        other = 1 - AXES.index(wall.axis)
        lo, hi = rect[other]
        in_face = touching[wall.name] & counted & (c[:, other] >= lo) & (c[:, other] <= hi)
        walls[:, w] = np.bincount(band_of[in_face], minlength=n_bands)
    return {"porosity_bands": porosity, "solid_volume_bands": volume,
            "coordination_bands": coord, "wall_contacts_bands": walls}


def core_porosity_bands(solid_volume_bands, edges, core) -> np.ndarray:
    """Porosity of the core in each band from its solid volumes (..., n_bands, n_classes)."""
    (x0, x1), (y0, y1) = core
    volumes = (x1 - x0) * (y1 - y0) * np.diff(np.asarray(edges, dtype=np.float64))
    return 1.0 - np.sum(solid_volume_bands, axis=-1) / volumes


def wall_zone_porosity_bands(porosity_bands, positions, length: float, width: float
                             ) -> np.ndarray:
    """Mean of each band's x profile over the positions within ``width`` of either x wall: the
    statistic that sees the loose, wall-hugging part of a rough top."""
    p = np.asarray(positions, dtype=np.float64)
    near = (p <= width) | (p >= length - width)
    return np.mean(np.asarray(porosity_bands)[..., near], axis=-1)


@dataclass(frozen=True)
class SteadyRange:
    """The window's bands [k0, k1) and what the rule found.

    steady: whether the height profile has a plateau the window lies on; reason: one line for
    the user; reference: the bands [r0, r1) that define the plateau.
    """

    k0: int
    k1: int
    steady: bool
    reason: str
    reference: tuple[int, int]


def _departures(statistic: np.ndarray, candidates: int, reference: tuple[int, int]
                ) -> tuple[np.ndarray, int, np.ndarray]:
    """(t, dof, mean): each candidate band's departure from the plateau in standard errors (the
    ensemble mean of band - the packing's own plateau, the mean of its reference bands, over
    its SE), the degrees of freedom of that SE and the mean departure itself."""
    values = statistic[:, :candidates]
    r0, r1 = reference
    plateau = np.mean(values[:, r0:r1], axis=1)  # the bands are equally high
    departure = values - plateau[:, None]
    s = summarize(departure)
    if values.shape[0] >= 2:
        # A floor for the standard error: with few packings one band's SE can be tiny by chance.
        sigma = np.maximum(s.sem, np.median(s.sem[r0:r1]))
        dof = values.shape[0] - 1
    else:
        # One packing: the scatter of its reference bands stands for a band's noise.
        sigma = np.full(candidates, np.std(departure[0, r0:r1], ddof=1))
        dof = r1 - r0 - 1
    # No scatter at all (identical bands): no departure, or an infinite one.
    t = np.where(s.mean == 0.0, 0.0, np.copysign(np.inf, s.mean))
    np.divide(s.mean, sigma, out=t, where=sigma > 0.0)
    return t, dof, s.mean


def fmt_z(z: float) -> str:
    """A height as the summaries print it: 4 significant digits (band edges such as 0.531429
    come from linspace)."""
    return f"{float(z):.4g}"


def _ends(t: np.ndarray, k: int, step: int, ramp: float, departs: float) -> bool:
    """Whether band k ends the steady range going outwards by step (t: departures in SE, ramp
    and departs: the thresholds of RAMP_SE and DEPARTURE_SE): it departs beyond ``departs`` and
    is the outermost band or its outer neighbour departs beyond ``ramp``, or it and its outer
    neighbour depart the same way beyond ``ramp``. A lone band beyond ``departs`` inside is
    taken for noise."""
    outer = k + step
    if not 0 <= outer < t.size:
        return bool(abs(t[k]) > departs)
    both = abs(t[k]) > ramp and abs(t[outer]) > ramp
    return bool(both and (np.sign(t[k]) == np.sign(t[outer]) or abs(t[k]) > departs))


def _extent(t: np.ndarray, start: int, step: int, ramp: float, departs: float) -> int:
    """From the band ``start`` outwards (step -1 or +1), the first band that ends the range
    (_ends); t.size or -1 when none does."""
    k = start
    while 0 <= k < t.size and not _ends(t, k, step, ramp, departs):
        k += step
    return k


def steady_range(edges, statistics, tops, cap_margin: float, names=None) -> SteadyRange:
    """The steady z range of an ensemble, in whole bands (docs/profiles.md gives the rule).

    statistics: per-packing band figures (R, n_bands) each (here the core porosity and the
    near-wall porosity), named by ``names`` in the reason (default "statistic 0", ...); tops:
    each packing's bed top max(z + r). Candidates are the bands
    that end at least cap_margin below the ensemble's mean top; their second quarter (at least
    two bands) is the reference plateau, above the floor layers and below the loose top; the
    window runs outwards from it, down and up, to the first bands that depart from the plateau
    in any statistic (_ends), then loses end bands while the first statistic drifts across it
    (_drifts). When the reference itself is not uniform (more than one of its bands departs, or
    it drifts) or there are too few candidates, no range is steady and ``steady`` is False: the
    window is then always the reference bands (all the candidates when there are too few), one
    rule whichever test failed, so that the same data give the same window.
    """
    edges = np.asarray(edges, dtype=np.float64)
    names = list(names) if names is not None else [f"statistic {i}"
                                                   for i in range(len(statistics))]
    mean_top = float(np.mean(tops))
    cap = mean_top - cap_margin
    candidates = int(np.count_nonzero(edges[1:] <= cap))
    if candidates < MIN_CANDIDATE_BANDS:
        k1 = max(1, candidates)
        return SteadyRange(0, k1, False, (
            f"no steady range: fewer than {MIN_CANDIDATE_BANDS} bands between the floor margin "
            f"z = {fmt_z(edges[0])} and {cap_margin:.4g} below the mean bed top {mean_top:.4g} "
            "(the bed is too shallow for a steady range: a taller container, or a looser "
            "window)"), (0, k1))
    r0 = candidates // 4
    reference = (r0, max(r0 + 2, (candidates + 1) // 2))
    # The larger departure (in SE) of the statistics, band by band (all have the same dof).
    found = [_departures(np.asarray(v, dtype=np.float64), candidates, reference)
             for v in statistics]
    each = np.stack([t for t, _, _ in found])
    which = np.argmax(np.abs(each), axis=0)
    t = each[which, np.arange(candidates)]
    ramp, departs = (critical_value(found[0][1], x) for x in (RAMP_SE, DEPARTURE_SE))
    inside = np.flatnonzero(np.abs(t[reference[0]:reference[1]]) > departs) + reference[0]
    if inside.size > 1:
        return SteadyRange(*reference, False, _not_uniform(
            edges, reference, inside, [names[which[k]] for k in inside],
            [found[which[k]][2][k] for k in inside], t[inside], departs), reference)
    k0 = _extent(t, reference[0] - 1, -1, ramp, departs) + 1
    k1 = _extent(t, reference[1], +1, ramp, departs)
    # A slow drift that no single band shows: drop end bands, the one further from the plateau
    # first, while the first statistic drifts across the window (_drifts).
    core = np.asarray(statistics[0], dtype=np.float64)
    while _drifts(core, edges, k0, k1):
        ends = [k for k in (k0, k1 - 1) if not reference[0] <= k < reference[1]]
        if not ends:
            return SteadyRange(k0, k1, False, (
                f"no steady range: the {names[0]} drifts with height across the reference "
                f"bands, z = {fmt_z(edges[k0])} to {fmt_z(edges[k1])}"), reference)
        if max(ends, key=lambda k: abs(t[k])) == k0:
            k0 += 1
        else:
            k1 -= 1
    ends = [f"the floor layers below z = {fmt_z(edges[k0])}" if k0 > 0 else None,
            f"the loose top above z = {fmt_z(edges[k1])}" if k1 < candidates else None]
    left_out = "; ".join(e for e in ends if e) or "nothing"
    return SteadyRange(k0, k1, True, (
        f"steady from z = {fmt_z(edges[k0])} to {fmt_z(edges[k1])} (left out: {left_out}; "
        f"candidates end {cap_margin:.4g} below the mean bed top {mean_top:.4g})"), reference)


def _not_uniform(edges, reference, bands, names, departures, t, departs: float) -> str:
    """The reason for a reference that is not uniform: which statistic departs in which band,
    by how much and by how many SE (departs: the threshold in SE)."""
    r0, r1 = reference
    parts = [f"the {name} of z = {fmt_z(edges[k])} to {fmt_z(edges[k + 1])} by {d:+.4f} "
             f"({abs(tk):.1f} SE)"
             for k, name, d, tk in zip(bands, names, departures, t, strict=True)]
    where = f"z = {fmt_z(edges[r0])} to {fmt_z(edges[r1])}"
    if r1 - r0 == 2:
        # Two bands depart from their own mean by equal and opposite amounts: they differ.
        head = (f"the two reference bands, {where}, differ: each departs from their mean by "
                f"more than {departs:.3g} SE")
    elif bands.size == r1 - r0:
        head = (f"all {r1 - r0} reference bands, {where}, depart from their mean by more than "
                f"{departs:.3g} SE")
    else:
        head = (f"{bands.size} of the {r1 - r0} reference bands, {where}, depart from their "
                f"mean by more than {departs:.3g} SE")
    return f"no steady range: not uniform: {head}: " + ", ".join(parts)


def _drifts(values: np.ndarray, edges: np.ndarray, k0: int, k1: int) -> bool:
    """Whether per-packing band values (R, n_bands) drift across bands [k0, k1) beyond their
    error bars: the test of the sweep's drift warning (significant, with the SE of the window's
    mean as the floor)."""
    change = summarize(drift(values, edges, k0, k1))
    mean_se = summarize(np.mean(values[:, k0:k1], axis=1)).sem
    return bool(significant(change.mean, change.sem, values.shape[0], mean_se))


def window_sum(band_values, k0: int, k1: int) -> np.ndarray:
    """Sum over bands [k0, k1) of per-packing band figures (R, n_bands, ...)."""
    return np.sum(np.asarray(band_values)[:, k0:k1], axis=1)


def window_profile(porosity_bands, edges, k0: int, k1: int) -> np.ndarray:
    """The x profile over bands [k0, k1): the band profiles weighted by their heights (exact,
    the solid areas and volumes add up)."""
    widths = np.diff(np.asarray(edges, dtype=np.float64))[k0:k1]
    solid = 1.0 - np.asarray(porosity_bands)[:, k0:k1]
    return 1.0 - np.einsum("rkp,k->rp", solid, widths) / widths.sum()


def drift(band_values, edges, k0: int, k1: int) -> np.ndarray:
    """Change across the window of a per-packing band figure (R, n_bands, ...): the slope of
    its height-weighted least-squares line through the bands [k0, k1), times the window's
    height. NaN for a window of one band."""
    e = np.asarray(edges, dtype=np.float64)
    values = np.asarray(band_values, dtype=np.float64)[:, k0:k1]
    if k1 - k0 < 2:
        return np.full((values.shape[0], *values.shape[2:]), np.nan)
    widths = np.diff(e)[k0:k1]
    z = 0.5 * (e[k0:k1] + e[k0 + 1:k1 + 1])
    zbar = np.sum(widths * z) / widths.sum()
    dz = widths * (z - zbar)
    slope = np.einsum("rk...,k->r...", values, dz) / np.sum(dz * (z - zbar))
    return slope * (e[k1] - e[k0])


def significant(change_mean, change_se, n, floor=0.0) -> np.ndarray:
    """Whether a mean change over n packings is real (beyond critical_value(n - 1) standard
    errors) and larger than ``floor`` (the error bar of the figure it would bias); False where
    the SE is unknown (n < 2)."""
    mean = np.abs(np.asarray(change_mean, dtype=np.float64))
    se = np.asarray(change_se, dtype=np.float64)
    if n < 2:
        return np.zeros(mean.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        return np.isfinite(se) & (mean > critical_value(n - 1) * se) & (mean > floor)
