"""Height bands, the steady-range rule, drift and the Student t thresholds (packbed.steady)."""

import math
import re

import numpy as np
import pytest
from engine_helpers import make_packing

from packbed import profiles as pr
from packbed import steady as st


def test_band_edges_take_the_nearest_whole_number_of_bands():
    np.testing.assert_allclose(st.band_edges(0.3, 1.0, 0.1), np.linspace(0.3, 1.0, 8))
    assert st.band_edges(2.4, 20.0, 0.8).size == 23  # 17.6 / 0.8 = 22 bands
    assert st.band_edges(0.0, 0.01, 1.0).size == 2  # at least one band
    with pytest.raises(ValueError, match="z0 < z1"):
        st.band_edges(1.0, 1.0, 0.1)


def _t_cdf(x, dof, n=200_001):
    """P(T <= x) by the trapezoid rule on Student's density (an independent check)."""
    t = np.linspace(0.0, x, n)
    c = math.gamma((dof + 1) / 2) / (math.sqrt(dof * math.pi) * math.gamma(dof / 2))
    density = c * (1.0 + t * t / dof) ** (-(dof + 1) / 2)
    return 0.5 + float(np.sum((density[1:] + density[:-1]) * np.diff(t)) / 2.0)


@pytest.mark.parametrize(("dof", "rtol"), [(1, 1e-9), (2, 1e-9), (3, 0.03), (10, 1e-3),
                                           (100, 1e-6)])
def test_critical_value_is_the_t_quantile_of_three_sigma(dof, rtol):
    p = 0.5 * (1.0 + math.erf(3.0 / math.sqrt(2.0)))
    x = st.critical_value(dof)
    # the tail probability beyond x, against the normal tail beyond 3 sigma
    assert 1.0 - _t_cdf(x, dof) == pytest.approx(1.0 - p, rel=rtol * x * 3)
    assert st.critical_value(10**9) == pytest.approx(3.0, rel=1e-8)
    assert st.critical_value(5, 2.0) < st.critical_value(5, 3.0)
    with pytest.raises(ValueError, match="dof must be at least 1"):
        st.critical_value(0)


def _ensemble(profile, n=200, noise=0.01, seed=1):
    rng = np.random.default_rng(seed)
    return np.asarray(profile)[None, :] + noise * rng.standard_normal((n, len(profile)))


EDGES = np.arange(0.0, 21.0)  # 20 bands of height 1
TOPS = np.full(200, 22.0)  # candidates: bands ending <= 22 - 2 = 20, all 20


def test_a_plateau_with_floor_layers_and_a_loose_top_is_cut_at_both():
    profile = np.full(20, 0.42)
    profile[0] = 0.45  # floor layering
    profile[14:] = [0.43, 0.46, 0.55, 0.7, 0.85, 0.95]  # the loose top
    found = st.steady_range(EDGES, [_ensemble(profile)], TOPS, 2.0)
    assert found.steady
    assert (found.k0, found.k1) == (1, 14)
    assert "floor layers below z = 1" in found.reason
    assert "loose top above z = 14" in found.reason


def _layered(height: int, floor: int, loose: int) -> np.ndarray:
    """Band statistics of a bed of ``height`` bands of height 1 above the floor margin: floor
    layers in the first ``floor`` bands, a loose top in the last ``loose`` (both far off)."""
    profile = np.full(height, 0.42)
    profile[:floor] = 0.5
    profile[height - loose:] = np.linspace(0.6, 0.9, loose)
    return profile


def test_steady_height_is_the_least_bed_height_with_a_steady_range():
    """Floor layers up to z = 3 and a loose top 5 deep above a margin of 2: the least height
    found is steady, one band less is not (its reference reaches into a departing layer)."""
    margin, floor, loose = 2.0, 3.0, 5.0
    height = st.steady_height(floor, loose, margin, 1.0)
    assert height == pytest.approx(10.0)  # 6 candidates, the reference z = 3 to 5
    for top, steady in ((height, True), (height - 1.0, False)):
        bands = int(top - margin)  # bands from the margin to the top, the last ones loose
        edges = margin + np.arange(bands + 1.0)
        profile = _layered(bands, int(floor - margin), int(loose))
        found = st.steady_range(edges, [_ensemble(profile)], np.full(200, top), margin)
        assert found.steady is steady, (top, found.reason)


def test_a_ramp_of_small_steps_ends_the_range():
    """Each band 2.5 SE above the last: none alone departs by 3 SE from its neighbour, but two
    in a row beyond 2 SE end the range."""
    profile = np.full(20, 0.42)
    se = 0.01 / math.sqrt(200)
    profile[15:] += 2.5 * se * np.arange(1, 6)
    found = st.steady_range(EDGES, [_ensemble(profile)], TOPS, 2.0)
    assert found.steady
    assert found.k1 in (15, 16)


def test_a_lone_outlier_inside_does_not_end_the_range():
    profile = np.full(20, 0.42)
    profile[16] += 5 * 0.01 / math.sqrt(200)
    found = st.steady_range(EDGES, [_ensemble(profile)], TOPS, 2.0)
    assert (found.k0, found.k1, found.steady) == (0, 20, True)


def test_a_bed_that_drifts_everywhere_has_no_steady_range():
    profile = np.linspace(0.60, 0.50, 20)  # K = 1 beds densify up from the floor
    found = st.steady_range(EDGES, [_ensemble(profile)], TOPS, 2.0)
    assert not found.steady
    assert (found.k0, found.k1) == found.reference == (5, 10)  # the fallback: the reference
    assert "not uniform" in found.reason


def test_without_a_steady_range_the_window_is_the_reference_whichever_test_failed():
    """A bed whose reference bands are not uniform and one whose reference only drifts (no band
    departs) both get the reference bands: one fallback rule, not one per failed test (issue
    10b: two ensembles of one bed got windows 0.12-0.84 and 0.28-0.48, 13 SE apart)."""
    uneven = np.full(20, 0.42)
    uneven[[5, 9]] += [0.01, -0.01]  # two reference bands depart by about 14 SE
    se = 0.01 / math.sqrt(200)
    sloped = 0.42 + 12.0 * se * np.linspace(-0.5, 0.5, 20)  # drifts, no band departs
    reasons = []
    for profile, seed in ((uneven, 1), (sloped, 5)):
        found = st.steady_range(EDGES, [_ensemble(profile, seed=seed)], TOPS, 2.0)
        assert not found.steady
        assert (found.k0, found.k1) == found.reference == (5, 10)
        reasons.append(found.reason)
    assert "not uniform" in reasons[0]
    assert "drifts" in reasons[1]


def test_a_bed_too_shallow_for_its_top_has_no_steady_range():
    found = st.steady_range(EDGES, [_ensemble(np.full(20, 0.4))], np.full(200, 4.5), 2.0)
    assert not found.steady
    assert (found.k0, found.k1) == (0, 2)
    assert "too shallow" in found.reason


def test_one_packing_uses_the_scatter_of_its_reference_bands():
    profile = np.full(20, 0.42)
    profile[15:] = [0.5, 0.6, 0.7, 0.8, 0.9]
    found = st.steady_range(EDGES, [_ensemble(profile, n=1)], TOPS[:1], 2.0)
    assert found.steady
    assert found.k1 == 15


def test_drift_of_a_linear_profile_is_its_change_across_the_window():
    z = 0.5 * (EDGES[:-1] + EDGES[1:])
    values = np.stack([0.4 + 0.001 * z, 0.5 - 0.002 * z])
    np.testing.assert_allclose(st.drift(values, EDGES, 2, 12), [0.01, -0.02], rtol=1e-12)
    assert np.isnan(st.drift(values, EDGES, 3, 4)).all()
    assert st.significant(0.01, 0.001, 50, floor=0.002)
    assert not st.significant(0.01, 0.001, 50, floor=0.02)  # within the figure's own SE
    assert not st.significant(0.01, 0.004, 50)
    assert not st.significant(0.01, np.nan, 1)


def test_band_figures_add_up_to_the_whole_window():
    packing = make_packing((0.05,), (1.0,), k=0.0, seed=3)
    c, r, box = pr.packing_arrays(packing)
    edges = st.band_edges(0.3, 0.7, 0.1)
    rect = ((0.3, 0.7), (0.3, 0.7))
    x = np.linspace(0.0, 1.0, 51)
    coordination = pr.coordination_numbers(c, r, box)
    bands = st.band_figures(c, r, box, edges, rect, rect, x, coordination=coordination)
    window = pr.Window(x0=0.3, x1=0.7, y0=0.3, y1=0.7, z0=0.3, z1=0.7)
    whole = pr.porosity_profile(c, r, box, x, window=window)
    np.testing.assert_allclose(st.window_profile(bands["porosity_bands"][None], edges, 0, 4)[0],
                               whole, rtol=0, atol=1e-13)
    bulk = 1.0 - st.core_porosity_bands(bands["solid_volume_bands"], edges, rect)
    assert np.mean(bulk) == pytest.approx(1.0 - pr.bulk_porosity(c, r, box, window=window,
                                                                  margin=0.0), abs=1e-13)
    count = bands["coordination_bands"].sum(axis=0)
    assert count[0] / count[1] == pytest.approx(
        pr.mean_coordination(c, r, box, window=window), rel=1e-12)
    density = pr.wall_contact_density(c, r, box, window=window)
    walls = bands["wall_contacts_bands"].sum(axis=0) / (0.4 * 0.4)
    np.testing.assert_allclose(walls, [density[name] for name in pr.SIDE_WALLS], rtol=1e-12)


def test_a_slow_drift_is_trimmed_by_the_drift_test():
    """A linear trend of 4 band SE over the bed: no band departs by 2 SE from the reference,
    but the whole drifts beyond 3 SE of the drift: end bands go until it no longer does."""
    se = 0.01 / math.sqrt(200)
    profile = 0.42 + 4.0 * se * np.linspace(-0.5, 0.5, 20)
    ensemble = _ensemble(profile, seed=5)
    assert st._drifts(ensemble, EDGES, 0, 20)
    found = st.steady_range(EDGES, [ensemble], TOPS, 2.0)
    assert found.k1 - found.k0 < 20
    assert found.k0 <= 5
    assert found.k1 >= 10  # the reference bands stay
    assert not st._drifts(ensemble, EDGES, found.k0, found.k1)


@pytest.mark.parametrize("kind", ["plane", "slab"])
def test_each_band_profile_is_the_profile_of_its_own_window(kind):
    """The one-pass band kernel (plane) and the per-band slab path against porosity_profile of
    each band's window, with discs cut by the y edges and by the band edges."""
    packing = make_packing((0.05, 0.02), (0.7, 0.3), k=0.0, seed=4)
    c, r, box = pr.packing_arrays(packing)
    edges = st.band_edges(0.25, 0.75, 0.1)
    rect = ((0.3, 0.7), (0.27, 0.71))
    x = np.linspace(0.0, 1.0, 41)
    width = None if kind == "plane" else 0.025
    bands = st.band_figures(c, r, box, edges, rect, rect, x, kind=kind, bin_width=width,
                            size_class=packing.size_class, n_classes=2)
    for k in range(edges.size - 1):
        window = pr.Window(y0=0.27, y1=0.71, z0=edges[k], z1=edges[k + 1])
        np.testing.assert_allclose(bands["porosity_bands"][k],
                                   pr.porosity_profile(c, r, box, x, window=window, kind=kind,
                                                       bin_width=width), rtol=0, atol=1e-13)
        bounds = np.array([[0.3, 0.7], [0.27, 0.71], [edges[k], edges[k + 1]]])
        for j in range(2):
            mine = packing.size_class == j
            assert bands["solid_volume_bands"][k, j] == pytest.approx(
                pr.solid_volume(c[mine], r[mine], bounds), rel=1e-12, abs=1e-15)


def test_a_reference_that_is_not_uniform_is_named_with_its_statistic_bands_and_size():
    """The reason names the statistic that departs, the bands, the departure and its SE."""
    core = _ensemble(np.full(20, 0.42), seed=2)
    wall = np.full(20, 0.50)
    wall[[6, 8]] += [0.01, -0.01]  # the near-wall porosity departs, about 14 SE each
    found = st.steady_range(EDGES, [core, _ensemble(wall, seed=3)], TOPS, 2.0,
                            names=("core porosity", "near-wall porosity"))
    assert not found.steady
    assert "2 of the 5 reference bands, z = 5 to 10, depart" in found.reason
    assert "the near-wall porosity of z = 6 to 7 by +0.0" in found.reason
    assert "the near-wall porosity of z = 8 to 9 by -0.0" in found.reason
    assert "core porosity" not in found.reason
    assert re.search(r"\(1\d\.\d SE\)", found.reason)


def test_two_reference_bands_that_differ_are_said_to_differ():
    """With two reference bands the paired departures are equal and opposite: "2 of them
    depart" would say nothing; the reason says that they differ."""
    edges = np.arange(0.0, 7.0)  # 6 candidates: reference bands 1 and 2
    profile = np.full(6, 0.42)
    profile[2] += 0.01
    found = st.steady_range(edges, [_ensemble(profile)], np.full(200, 8.0), 2.0)
    assert found.reference == (1, 3)
    assert not found.steady
    assert "the two reference bands, z = 1 to 3, differ" in found.reason
    assert "of them depart" not in found.reason


def test_band_edges_are_printed_to_four_significant_digits():
    edges = np.linspace(0.12, 0.84, 15)  # edges[8] = 0.531429...
    profile = np.full(14, 0.42)
    profile[8:] = 0.6  # the loose top
    found = st.steady_range(edges, [_ensemble(profile)], np.full(200, 1.0), 0.12)
    assert found.steady
    assert found.k1 == 8
    assert "the loose top above z = 0.5314;" in found.reason
    assert "0.531429" not in found.reason
    assert st.fmt_z(0.5314285714) == "0.5314"
    assert st.fmt_z(14.4) == "14.4"
    assert st.fmt_z(12.0) == "12"


@pytest.mark.parametrize("values", [np.linspace(0.0, 1.0, 11),
                                    np.array([0.0, 0.01, 0.5, 0.51, 0.52, 3.0]),
                                    np.array([2.0, 2.0, 2.0])])
def test_band_kernel_search_is_searchsorted(values):
    """The band kernel's search from an even-spacing guess gives np.searchsorted's index on
    any ascending array, values on the points, between, outside and repeated included."""
    from packbed.kernels.bands import _search

    probes = np.concatenate([values, values + 1e-12, values - 1e-12, [-5.0, 7.0, 0.505]])
    for v in probes:
        for right, side in ((False, "left"), (True, "right")):
            assert _search(values, v, right) == np.searchsorted(values, v, side=side)
