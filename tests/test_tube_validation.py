"""scripts/tube_validation.py's own arithmetic: Mueller's correlation and the profile extrema."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "tube_validation.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("tube_validation", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_mueller_is_one_at_the_wall_and_its_bulk_far_away(script):
    """eps(0) = 1; far from the wall the bulk value 0.365 + 0.220 / (D/d)."""
    assert script.mueller(np.array([0.0]), 20.0)[0] == pytest.approx(1.0, abs=1e-12)
    assert script.mueller(np.array([60.0]), 20.0)[0] == pytest.approx(0.365 + 0.011, abs=1e-6)
    assert np.isnan(script.mueller(np.array([0.0, 1.0]), 2.01)).all()  # no positive damping


def test_first_minimum_and_the_maximum_after_it(script):
    """On a damped cosine 1 - cos-like profile the extrema fall where they are built."""
    s = np.linspace(0.0, 4.0, 4001)
    eps = 0.4 + 0.6 * np.cos(2 * math.pi * s / 0.9) * np.exp(-s)
    found = script._extrema(s, eps)
    assert found["min1_position"] == pytest.approx(0.45 - 0.9 / (2 * math.pi) * math.atan(
        0.9 / (2 * math.pi)), abs=2e-3)
    assert found["max1_position"] > found["min1_position"]
    assert found["min1_value"] < 0.4 < found["max1_value"]


def test_the_area_a_touching_sphere_covers_of_a_coaxial_cylinder(script):
    """Against packbed.radial's exact surface porosity of one sphere touching the wall of a tube
    (R = 0.6, 1.5 and 25 d), and the flat-wall limit pi x (d - x)."""
    from packbed.radial import surface_porosity

    r = 0.5
    # R = 0.6: near the axis the sphere's chord spans the whole circle (the second branch)
    for radius, xs in ((1.5, (0.02, 0.1, 0.5, 0.9)), (25.0, (0.02, 0.3)), (0.6, (0.3, 0.55))):
        centre = np.array([[radius + (radius - r), radius, 2.0]])  # axis at (R, R), +x side
        for x in xs:
            eps = surface_porosity(centre, np.array([r]), np.array([radius - x]),
                                   axis=(radius, radius), tube_radius=radius, z=(1.0, 3.0))[0]
            exact = (1.0 - eps) * 2.0 * math.pi * (radius - x) * 2.0
            assert script.touching_cap_area(x, r, radius) == pytest.approx(exact, rel=1e-6)
    assert script.touching_cap_area(0.1, r, 1e6) == pytest.approx(math.pi * 0.1 * 0.9, rel=1e-5)


def test_n_w_from_the_profile_is_the_count_when_only_wall_spheres_reach_the_wall(script):
    """A ring of spheres touching the wall, apart from each other: the profile's estimate of
    n_w at the first point off the wall is their number per wall area times d^2."""
    from packbed.radial import surface_porosity

    radius, r, n, height = 5.0, 0.5, 12, 4.0
    phi = 2.0 * math.pi * np.arange(n) / n
    z = np.where(np.arange(n) % 2, 1.5, 2.5)
    centres = np.column_stack([radius + (radius - r) * np.cos(phi),
                               radius + (radius - r) * np.sin(phi), z])
    s = np.array([0.0, 0.02, 0.04])
    eps = surface_porosity(centres, np.full(n, r), radius - s, axis=(radius, radius),
                           tube_radius=radius, z=(0.0, height))
    profiles = np.vstack([eps] * 3)
    case = {"d": 1.0, "dd": 2.0 * radius, "s": s, "profile": eps, "profiles": profiles,
            "wall_density": (n / (math.pi * 2.0 * radius * height), 0.0, 3)}
    found = script.wall_layer(case)
    assert found["nw"] == pytest.approx(n / (2.0 * math.pi * radius * height))
    assert found["nw_profile"] == pytest.approx(found["nw"], rel=1e-5)
    assert found["dense_share"] == pytest.approx(found["nw"] * math.sqrt(3.0) / 2.0)


def test_the_box_and_tube_verdict_follows_the_standard_error(script):
    pair = {"box": {"bulk": 0.4150, "se": 0.0002, "clear": 4.0},
            "tube": {"bulk": 0.4153, "se": 0.0002, "clear": 4.0}}
    diff, se, sentence = script.box_tube_sentence(pair)
    assert diff == pytest.approx(0.0003)
    assert se == pytest.approx(math.hypot(0.0002, 0.0002))
    assert "consistent: within 2 standard errors" in sentence
    assert "(+1.1 SE)" in sentence
    pair["tube"]["bulk"] = 0.4200
    assert "a difference beyond 2 standard errors" in script.box_tube_sentence(pair)[2]


def test_the_cores_from_profiles_are_the_volume_porosities(script):
    """A box's x profile averaged over [c, L - c] and a tube's radial profile weighted by the
    radius over rho <= R - c give the core's volume porosity: on profiles whose core value is
    known (a linear x profile; eps = a + b rho^2 in the tube, whose disc mean is a + b R_c^2/2)."""
    x = np.linspace(0.0, 20.0, 1001)
    box = np.vstack([0.4 + 0.01 * x, 0.5 + 0.0 * x])
    assert script.core_from_profiles("box", x, box, 20.0, 4.0) == pytest.approx([0.5, 0.5])
    size, s = 22.0, np.arange(0.0, 11.0 + 1e-9, 0.02)
    rho = 0.5 * size - s
    tube = (0.4 + 0.001 * rho**2)[None, :]
    core = 0.5 * size - 4.0
    assert script.core_from_profiles("tube", s, tube, size, 4.0)[0] == pytest.approx(
        0.4 + 0.001 * core**2 / 2.0, rel=1e-6)


def test_the_box_vs_tube_job_compares_equal_cross_sections_heights_and_windows(script):
    """jobs/box-vs-tube.yaml: a square box and a tube of the same cross-section area, the same
    sizes, heights and window, the box's y window 4 d clear of its y walls (its 4 d core)."""
    from packbed.config import expand_cases, load_config

    box, tube = expand_cases(load_config(script.BOX_TUBE_CONFIG.read_text()))
    assert not box.tube
    assert tube.tube
    lx, ly = box.params.box.lx, box.params.box.ly
    assert lx == ly
    assert math.pi * tube.params.box.diameter**2 / 4.0 == pytest.approx(lx * ly, rel=1e-12)
    assert box.params.box.height == tube.params.box.height
    assert box.params.sizes == tube.params.sizes
    assert box.params.adhesion == tube.params.adhesion
    assert tuple(box.params.analysis.window.z) == tube.tube_window()
    d = box.diameter()
    assert tuple(box.params.analysis.window.y) == (4.0 * d, lx - 4.0 * d)
