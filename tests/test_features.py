"""packbed.features: profile figures on synthetic profiles with known extrema and known noise."""

import numpy as np
import pytest

from packbed.features import (
    FEATURES,
    Estimate,
    feature_estimates,
    jackknife,
    profile_features,
)
from packbed.stats import summarize

SPACING = 0.01  # diameters
S = np.arange(0.0, 5.0 + SPACING / 2, SPACING)
BULK, PERIOD, DECAY = 0.42, 1.0, 1.0


def _damped_cosine(s):
    """1 at the wall, minima at odd half periods (shifted in by the damping), bulk 0.42."""
    return BULK + (1.0 - BULK) * np.cos(2.0 * np.pi * s / PERIOD) * np.exp(-s / DECAY)


def _smooth_noise(rng, rows, sd):
    """Noise of standard deviation ``sd`` at each point, correlated over about 0.08 diameters.

    A plane's porosity is continuous in x, so a packing's profile deviates smoothly from the
    mean: white noise per point would be a different (and for extrema, pathological) case.
    """
    kernel = np.exp(-0.5 * (np.arange(-30, 31) / 8.0) ** 2)
    kernel /= np.sqrt(np.sum(kernel ** 2))
    white = rng.normal(0.0, 1.0, (rows, S.size + kernel.size - 1))
    return sd * np.array([np.convolve(row, kernel, mode="valid") for row in white])


def test_parabola_refines_an_extremum_between_points():
    # A parabola with its vertex 0.3 spacing off a sample point is found exactly.
    s = S[:120]
    y = 0.5 + 2.0 * (s - 0.473) ** 2 - (s > 0.8) * 10.0 * (s - 0.8) ** 2
    found = profile_features(s, y, diameter=1.0)
    assert found["min1_position"] == pytest.approx(0.473, abs=1e-12)
    assert found["min1_value"] == pytest.approx(0.5, abs=1e-12)


def test_noise_free_damped_cosine():
    found = profile_features(S, _damped_cosine(S), diameter=1.0)
    assert found["wall"] == 1.0
    # d/ds [cos(2 pi s) exp(-s)] = 0: tan(2 pi s) = -1/(2 pi); first root after 0.25.
    first = (np.pi - np.arctan(1.0 / (2.0 * np.pi))) / (2.0 * np.pi)
    assert found["min1_position"] == pytest.approx(first, abs=1e-4)
    assert found["max1_position"] == pytest.approx(first + 0.5, abs=1e-4)
    assert found["min2_position"] == pytest.approx(first + 1.0, abs=1e-4)
    assert found["period_minima"] == pytest.approx(PERIOD, abs=2e-4)
    assert found["period_maxima"] == pytest.approx(PERIOD, abs=2e-4)
    assert found["min1_value"] == pytest.approx(_damped_cosine(first), abs=1e-5)
    assert found["bulk"] == pytest.approx(BULK, abs=2e-3)
    assert found["min1_depth"] == pytest.approx(BULK - _damped_cosine(first), abs=2e-3)
    assert found["decay_length"] == pytest.approx(DECAY, rel=0.1)
    # The envelope 0.58 exp(-s) reaches 0.01 near ln(58) = 4.06 (its r.m.s.: somewhat sooner).
    assert 3.0 < found["damping_length"] < 4.1


def test_positions_scale_with_the_diameter():
    d = 0.25  # a power of two: s * d / d is exact, so the same points fall in each window
    a = profile_features(S, _damped_cosine(S), diameter=1.0)
    b = profile_features(S * d, _damped_cosine(S), diameter=d)
    for name in FEATURES:
        assert b[name] == pytest.approx(a[name], rel=1e-9, nan_ok=True)


def test_a_monotonic_profile_has_no_extrema():
    found = profile_features(S, BULK + (1.0 - BULK) * np.exp(-3.0 * S), diameter=1.0)
    for name in ("min1_value", "min1_position", "max1_position", "period_minima"):
        assert np.isnan(found[name])
    assert found["wall"] == 1.0


def test_delete_one_jackknife_of_a_mean_is_its_standard_error():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(25, 4))
    value, se = jackknife(x, lambda rows: rows.mean(axis=0), groups=25)
    summary = summarize(x)
    np.testing.assert_allclose(value, summary.mean, rtol=1e-12)
    np.testing.assert_allclose(se, summary.sem, rtol=1e-10)


def test_jackknife_refuses_too_few_samples():
    with pytest.raises(ValueError, match="two samples"):
        jackknife(np.ones((1, 3)), np.mean)


def test_jackknife_se_matches_the_spread_over_independent_ensembles():
    """Each figure's jackknife SE against its spread over 80 independent ensembles of 60."""
    rng = np.random.default_rng(2016)
    true = _damped_cosine(S)
    values, ses = [], []
    for _ in range(80):
        profiles = true + _smooth_noise(rng, 60, 0.03)
        est = feature_estimates(S, profiles, diameter=1.0, groups=20)
        values.append([est[name].value for name in FEATURES])
        ses.append([est[name].se for name in FEATURES])
    values, ses = np.array(values), np.array(ses)
    for i, name in enumerate(FEATURES):
        spread = np.std(values[:, i], ddof=1)
        if name == "wall":  # the noise reaches the first point too
            assert spread > 0.0
        typical = np.sqrt(np.mean(ses[:, i] ** 2))
        assert typical == pytest.approx(spread, rel=0.3), name


def test_positions_carry_the_sampling_resolution():
    """A position read off a profile sampled every dx is known to dx / sqrt(12) at best (the
    parabola vertex of a cusp moves with dx); periods combine two positions. Values and
    jackknife SEs are not changed by it."""
    s = np.linspace(0.0, 4.0, 401)
    rng = np.random.default_rng(3)
    profiles = 0.42 + 0.3 * np.exp(-s) * np.cos(2.0 * np.pi * s) + 0.01 * rng.standard_normal(
        (30, s.size))
    found = feature_estimates(s, profiles, diameter=0.5, groups=10)
    dx = 0.01 / 0.5
    assert found["min1_position"].resolution == pytest.approx(dx / np.sqrt(12.0))
    assert found["period_minima"].resolution == pytest.approx(dx / np.sqrt(6.0))
    assert found["min1_value"].resolution == 0.0
    assert Estimate(1.0, 0.03, 0.04).uncertainty == pytest.approx(0.05)
