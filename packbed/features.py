"""Figures of a near-wall porosity profile, with standard errors by the jackknife over packings.

A single packing's profile is too noisy for its extrema, so every figure is measured on the mean
profile of an ensemble, and its standard error comes from the delete-group jackknife: the figure
of the mean over all packings but one group, for each group (docs/validation.md, "Definitions").
Positions are distances from the wall; figures that are lengths are in sphere diameters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from packbed.stats import summarize

# The figures profile_features measures, in the order reports list them.
FEATURES = ("wall", "min1_value", "min1_position", "max1_value", "max1_position",
            "min2_position", "max2_position", "period_minima", "period_maxima",
            "decay_length", "damping_length", "bulk", "min1_depth")
# Jackknife groups by default: enough for the SE's own error to be about 11 % (1/sqrt(2(G-1))),
# few enough that the figure is recomputed only G times.
DEFAULT_GROUPS = 40
# The bulk is the mean profile's average from this distance from the wall on [diameters].
DEFAULT_BULK_FROM = 3.0
# The envelope fit leaves out windows starting closer to the wall than this [diameters]: the
# first half diameter is the wall's own dip, not the damped oscillation.
ENVELOPE_FROM = 0.5
# The damping length is where the fitted envelope of the deviation from the bulk reaches this.
DEFAULT_TOLERANCE = 0.01


@dataclass(frozen=True)
class Estimate:
    """A figure, its jackknife standard error (nan where it cannot be estimated) and, for a
    position or a period, the resolution of the profile's sampling (a spacing dx reads a
    position to dx / sqrt(12); the parabola through three points is unbiased only for a smooth
    extremum, and the first maximum is a cusp: its parabola vertex moves with dx by up to about
    0.2 dx). ``uncertainty`` combines the two, and is what a comparison should use."""

    value: float
    se: float
    resolution: float = 0.0

    @property
    def uncertainty(self) -> float:
        return float(np.hypot(self.se, self.resolution))


# Figures read off the profile's positions, and how many positions each combines.
_POSITIONS = {"min1_position": 1, "max1_position": 1, "min2_position": 1, "max2_position": 1,
              "period_minima": 2, "period_maxima": 2}


def _parabola_vertex(x: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """(position, value) of the parabola through points i-1, i, i+1 (equal spacing)."""
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    curvature = y0 - 2.0 * y1 + y2
    if curvature == 0.0:
        return float(x[i]), float(y1)
    offset = 0.5 * (y0 - y2) / curvature
    return float(x[i] + offset * (x[i + 1] - x[i])), float(y1 - 0.25 * (y0 - y2) * offset)


def _extremum(x: np.ndarray, y: np.ndarray, start: float, width: float,
              kind: str) -> tuple[float, float]:
    """The lowest (kind 'min') or highest point in (start, start + width], parabola-refined.

    nan, nan when the profile has no point there or its extreme point is at an end of the range
    (then the range holds no interior extremum, as on a profile that decays monotonically).
    """
    if not np.isfinite(start):
        return np.nan, np.nan
    inside = np.flatnonzero((x > start) & (x <= start + width))
    if inside.size < 3 or not np.all(np.isfinite(y[inside])):
        return np.nan, np.nan
    pick = np.argmin if kind == "min" else np.argmax
    i = int(inside[pick(y[inside])])
    if i in (inside[0], inside[-1]):
        return np.nan, np.nan
    return _parabola_vertex(x, y, i)


def _envelope(s: np.ndarray, deviation: np.ndarray, noise: np.ndarray,
              fit_to: float, tolerance: float) -> tuple[float, float]:
    """(decay length, damping length) of the deviation's envelope, in the units of ``s``.

    rms(s0) is the r.m.s. deviation over [s0, s0 + 1) less the noise's share (the mean squared
    SE there); ln rms is fitted by a least-squares line over the windows starting in
    [ENVELOPE_FROM, fit_to - 1] (the wall's own dip is left out), so that
    rms ~ A exp(-s0 / decay). The damping length is where that envelope reaches ``tolerance``.
    A fit is smooth in the data, which a threshold crossing is not (its jackknife SE is not).
    """
    n = int(np.count_nonzero(s <= s[-1] - 1.0))
    cum = np.concatenate(([0.0], np.cumsum(deviation ** 2 - noise ** 2)))
    ends = np.searchsorted(s, s[:n] + 1.0, side="left")
    mean_square = (cum[ends] - cum[:n]) / (ends - np.arange(n))
    use = (s[:n] >= ENVELOPE_FROM) & (s[:n] <= fit_to - 1.0) & (mean_square > 0.0)
    if np.count_nonzero(use) < 3:
        return np.nan, np.nan
    slope, intercept = np.polyfit(s[:n][use], 0.5 * np.log(mean_square[use]), 1)
    if not slope < 0.0:
        return np.nan, np.nan
    return float(-1.0 / slope), float((np.log(tolerance) - intercept) / slope)


def profile_features(distance, mean, se=None, *, diameter: float,
                     bulk_from: float = DEFAULT_BULK_FROM,
                     tolerance: float = DEFAULT_TOLERANCE) -> dict[str, float]:
    """The figures of one mean profile (distance from the wall [L] -> porosity), by FEATURES.

    wall: the value at the first point; min1/max1: the first minimum in (0, 1] diameter and the
    maximum within one diameter after it, min2/max2 the next ones alike (positions parabola-
    refined, in diameters); period_minima/maxima: their spacings; bulk: the mean from bulk_from
    diameters on; decay_length and damping_length: see _envelope (``se``, the profile's SE, is
    the noise; its fit ends at bulk_from); min1_depth: bulk - min1_value, how far the first
    minimum dips below the bulk (jackknifed as one figure, so its SE sees their correlation).
    """
    s = np.asarray(distance, dtype=np.float64) / float(diameter)
    y = np.asarray(mean, dtype=np.float64)
    if s.ndim != 1 or y.shape != s.shape or s.size < 3:
        raise ValueError(f"distance {s.shape} and profile {y.shape}: equal 1-d arrays needed")
    if np.any(np.diff(s) <= 0.0):
        raise ValueError("distances must increase")
    noise = np.zeros_like(y) if se is None else np.nan_to_num(np.asarray(se, dtype=np.float64))
    out = dict.fromkeys(FEATURES, np.nan)
    out["wall"] = float(y[0])
    out["min1_position"], out["min1_value"] = _extremum(s, y, s[0], 1.0, "min")
    out["max1_position"], out["max1_value"] = _extremum(s, y, out["min1_position"], 1.0, "max")
    out["min2_position"], _ = _extremum(s, y, out["max1_position"], 1.0, "min")
    out["max2_position"], _ = _extremum(s, y, out["min2_position"], 1.0, "max")
    out["period_minima"] = out["min2_position"] - out["min1_position"]
    out["period_maxima"] = out["max2_position"] - out["max1_position"]
    tail = s >= bulk_from
    if np.count_nonzero(tail) and np.all(np.isfinite(y[tail])):
        out["bulk"] = float(np.mean(y[tail]))
        out["min1_depth"] = out["bulk"] - out["min1_value"]
        finite = np.isfinite(y)
        out["decay_length"], out["damping_length"] = _envelope(
            s[finite], y[finite] - out["bulk"], noise[finite], bulk_from, tolerance)
    return out


def jackknife(samples, statistic: Callable[[np.ndarray], np.ndarray],
              groups: int = DEFAULT_GROUPS) -> tuple[np.ndarray, np.ndarray]:
    """(statistic of all samples, its delete-group jackknife standard error).

    The samples (first axis) are cut into ``groups`` contiguous groups of near-equal size
    (fewer samples: one each); theta_g is the statistic without group g and
    SE^2 = (G - 1)/G * sum_g (theta_g - mean theta)^2. Needs at least two samples.
    """
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim < 1 or x.shape[0] < 2:
        raise ValueError("the jackknife needs at least two samples")
    if groups < 2:
        raise ValueError(f"groups must be at least 2, got {groups}")
    g = min(int(groups), x.shape[0])
    members = np.array_split(np.arange(x.shape[0]), g)
    full = np.asarray(statistic(x), dtype=np.float64)
    keep = np.ones(x.shape[0], dtype=bool)
    thetas = []
    for group in members:
        keep[group] = False
        thetas.append(np.asarray(statistic(x[keep]), dtype=np.float64))
        keep[group] = True
    thetas = np.stack(thetas)
    se = np.sqrt((g - 1) / g * np.sum((thetas - thetas.mean(axis=0)) ** 2, axis=0))
    return full, se


def feature_estimates(distance, profiles, *, diameter: float, groups: int = DEFAULT_GROUPS,
                      bulk_from: float = DEFAULT_BULK_FROM,
                      tolerance: float = DEFAULT_TOLERANCE) -> dict[str, Estimate]:
    """Every figure of FEATURES on the mean of ``profiles`` (R, n), with its jackknife SE."""

    def figures(rows: np.ndarray) -> np.ndarray:
        summary = summarize(rows)
        found = profile_features(distance, summary.mean, summary.sem, diameter=diameter,
                                 bulk_from=bulk_from, tolerance=tolerance)
        return np.array([found[name] for name in FEATURES])

    values, ses = jackknife(profiles, figures, groups)
    spacing = float(np.median(np.diff(np.asarray(distance, dtype=np.float64)))) / diameter
    return {name: Estimate(float(v), float(e),
                           spacing * np.sqrt(_POSITIONS.get(name, 0) / 12.0))
            for name, v, e in zip(FEATURES, values, ses, strict=True)}
