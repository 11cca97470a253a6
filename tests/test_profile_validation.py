"""The wall profile of engine packings against exact near-wall laws and the paper's Fig. 2.

Case: monodisperse r = 0.05 in the unit cube, K = K_wall = 0 (Dyachenko & Dyachenko, Theor. Found.
Chem. Eng. 50 (2016), Fig. 2; figures in ../shared/reference/anchors.md). Profiles of the plane
x = const in the default window (3 diameters clear of the y walls, floor and top), folded.
"""

import numpy as np
import pytest

from packbed import profiles as pr
from packbed import stats
from packbed.packing import Box, ConstantAdhesion, DiscreteSizes, PackingSpec, build_packing

RADIUS = 0.05
DIAMETER = 2 * RADIUS
N_PACKINGS = 80
POSITIONS = np.linspace(0.0, 1.0, 2001)  # spacing 0.005 d


def _extrema(values):
    """Indices where the discrete slope changes sign (local minima and maxima)."""
    slope = np.diff(values)
    return np.nonzero(slope[:-1] * slope[1:] < 0)[0] + 1


@pytest.fixture(scope="module")
def fig2():
    spec = PackingSpec(sizes=DiscreteSizes((RADIUS,), (1.0,)), box=Box(1.0, 1.0, 1.0),
                       adhesion=ConstantAdhesion(0.0))
    profiles, bulks, wall_density = [], [], []
    for replica in range(N_PACKINGS):
        rng = np.random.default_rng(np.random.SeedSequence([2016, 0, replica]))
        c, r, box = pr.packing_arrays(build_packing(spec, rng))
        window = pr.default_window(c, r, box)
        profiles.append(pr.porosity_profile(c, r, box, POSITIONS, window=window))
        bulks.append(pr.bulk_porosity(c, r, box, window=window))
        density = pr.wall_contact_density(c, r, box, window=window)
        wall_density.append(0.5 * (density["x0"] + density["x1"]))
    folded = pr.fold(POSITIONS, np.array(profiles), 1.0, radii=[RADIUS])
    return {"d": folded.distance_d, "profile": stats.summarize(folded.values),
            "bulk": stats.summarize(np.array(bulks)), "n_w": float(np.mean(wall_density)),
            "raw": np.array(profiles)}


def test_porosity_is_one_at_both_walls(fig2):
    # a sphere touches a flat wall at one point and none crosses it (K_wall = 0); a wall sphere's
    # centre lies at r to rounding, so its section there is of the order of r^2 * 1e-16
    assert np.all(np.abs(1.0 - fig2["raw"][:, [0, -1]]) < 1e-12)


def test_initial_slope_is_minus_pi_n_w_d(fig2):
    # 1 - eps(x) = n_w pi x (d - x) while only the wall spheres reach in (anchors.md, derived)
    dx = (fig2["d"][1] - fig2["d"][0]) * DIAMETER
    measured = (1.0 - fig2["profile"].mean[1]) / dx
    predicted = np.pi * fig2["n_w"] * (DIAMETER - dx)
    assert measured == pytest.approx(predicted, rel=0.02)


def test_damped_oscillation_with_a_period_near_one_diameter(fig2):
    mean, d = fig2["profile"].mean, fig2["d"]
    bulk = float(fig2["bulk"].mean)
    ext = [i for i in _extrema(mean) if d[i] < 3.0]
    first_min, first_max, second_min, second_max = ext[:4]
    # the paper's Fig. 2: first minimum 0.38 at 1.5 radii, maximum 0.55 at 2 radii
    assert d[first_min] == pytest.approx(0.75, abs=0.08)
    assert d[first_max] == pytest.approx(1.0, abs=0.05)
    assert mean[first_min] == pytest.approx(0.38, abs=0.04)
    assert mean[first_max] == pytest.approx(0.55, abs=0.06)
    # one diameter, give or take (Mueller's flat-wall period: 0.84 d)
    assert 0.6 < d[second_min] - d[first_min] < 1.1
    assert 0.7 < d[second_max] - d[first_max] < 1.1
    # damped: each extremum lies closer to the bulk than the previous one of its kind
    assert abs(mean[second_min] - bulk) < abs(mean[first_min] - bulk)
    assert abs(mean[second_max] - bulk) < abs(mean[first_max] - bulk)


def test_bulk_value_reached_within_three_diameters(fig2):
    summary = fig2["profile"]
    beyond = fig2["d"] >= 3.0
    deviation = np.abs(summary.mean[beyond] - fig2["bulk"].mean)
    assert np.all(deviation < 0.01 + 3 * summary.sem[beyond])


def test_bulk_porosity_matches_sequential_deposition(fig2):
    # the paper's bulk 0.42; Visscher & Bolsterli (1972): packing fraction about 0.58
    assert float(fig2["bulk"].mean) == pytest.approx(0.42, abs=0.015)
    assert float(fig2["bulk"].sem) < 0.002
