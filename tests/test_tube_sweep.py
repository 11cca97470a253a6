"""The sweep in a tube (issue 14): each packing's radial porosity profile against the distance from
the wall and the porosity of its window, their ensemble means and standard errors in the results
file with units and dimension scales, the same file on 1 and 2 ranks, and the strict config."""

import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

from packbed import campaign, parallel, sweep
from packbed.config import ConfigError, RadialAnalysisConfig, expand_cases, load_config
from packbed.io import read_results, result_differences
from packbed.radial import radial_profile, shell_porosity

# D/d = 4, about 110 spheres of r = 0.05 a packing: a fraction of a second each.
CONFIG = """\
base_seed: 3
name: tube
replicas: 3
box: {tube: {diameter: 0.4, height: 0.8}}
sizes: {radii: [0.05]}
analysis: {radial: {spacing: 0.1, z: [0.2, 0.45]}}
"""


def _env():
    env = {k: v for k, v in os.environ.items() if k not in parallel.LAUNCHER_VARIABLES}
    env["NUMBA_NUM_THREADS"] = "1"
    return env


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("tube")
    (directory / "tube.yaml").write_text(CONFIG)
    return directory


@pytest.fixture(scope="module")
def results(workdir):
    out = workdir / "tube.h5"
    assert sweep.main([str(workdir / "tube.yaml"), "-o", str(out), "-q"]) == sweep.EXIT_OK
    return out


def test_a_tube_sweep_stores_the_radial_profile_with_units_scales_and_errors(results):
    with h5py.File(results, "r") as f:
        g = f["case_000"]
        distance = g["wall_distance"][()]
        assert distance[0] == 0.0
        assert distance[-1] == pytest.approx(2.0)
        np.testing.assert_allclose(np.diff(distance), 0.1)
        assert g["wall_distance"].attrs["units"] == "d"
        assert g.attrs["diameter"] == pytest.approx(0.1)
        profile = g["porosity_radial"][()]
        assert profile.shape == (3, distance.size)
        # Spheres inside the tube meet its wall in points: 1 at the wall, to rounding (the
        # engine's wall contacts lie up to an ulp past the wall, which leaves ~1e-16 of area).
        np.testing.assert_allclose(profile[:, 0], 1.0, rtol=0, atol=1e-15)
        assert np.all(profile[:, 1] < 1.0)
        assert np.all((profile >= 0.0) & (profile <= 1.0))
        for name in ("porosity_radial", "porosity_radial_mean", "porosity_radial_se",
                     "porosity_radial_n"):
            ds = g[name]
            assert ds.attrs["units"] == "1"
            assert [s.name for s in ds.dims[ds.ndim - 1].values()] == [g["wall_distance"].name]
        assert [s.name for s in g["porosity_radial"].dims[0].values()] == [g["replica"].name]
        np.testing.assert_allclose(g["porosity_radial_mean"][()], profile.mean(axis=0))
        np.testing.assert_allclose(g["porosity_radial_se"][()],
                                   profile.std(axis=0, ddof=1) / np.sqrt(3))
        assert np.all(g["porosity_radial_n"][()] == 3)
        eps = g["window_porosity"][()]
        assert eps.shape == (3,)
        assert np.all((eps > 0.3) & (eps < 0.7))
        assert g["window_porosity_se"][()] == pytest.approx(eps.std(ddof=1) / np.sqrt(3))
        assert list(g.attrs["window_z"]) == [0.2, 0.45]
        assert g.attrs["window_rule"] == "given"
        assert g["parameters/analysis/radial/spacing"][()] == 0.1
        # The box's datasets and scales are not there.
        for name in ("x", "porosity", "bulk_porosity", "window", "z_band_edges", "wall"):
            assert name not in g, name


def test_the_stored_profile_is_the_radial_profile_of_the_rebuilt_packing(results):
    """Replica 1 rebuilt from its seed: the sweep's numbers are packbed.radial's."""
    cfg = load_config(CONFIG)
    case = expand_cases(cfg)[0]
    packing, arrays, _ = campaign.build_and_analyse(cfg, case, 1)
    tube = packing.spec.box
    where = {"axis": tube.axis, "tube_radius": 0.5 * tube.diameter, "z": (0.2, 0.45)}
    expected = radial_profile(packing.centers, packing.radii, case.wall_distances(), **where)
    data = read_results(results)
    np.testing.assert_array_equal(data["/case_000/porosity_radial"][1], expected.porosity)
    np.testing.assert_array_equal(arrays["porosity_radial"], expected.porosity)
    assert data["/case_000/window_porosity"][1] == shell_porosity(
        packing.centers, packing.radii, [0.0, 0.2], **where)[0]


def test_the_shell_kind_and_the_default_window():
    cfg = load_config(CONFIG.replace("spacing: 0.1, z: [0.2, 0.45]",
                                     "spacing: 0.25, kind: shell, bin_width: 0.5")
                      .replace("height: 0.8", "height: 1.0"))
    case = expand_cases(cfg)[0]
    # 3 d above the floor to 6 d below the top: the bed's top lies below 1.0, its loose top 3 d
    # below that, so a window ending 3 d below the top always took it in.
    assert case.tube_window() == pytest.approx((0.3, 0.4))
    arrays = campaign.build_and_analyse(cfg, case, 0)[1]
    assert arrays["porosity_radial"].shape == (9,)
    assert np.all((arrays["porosity_radial"] >= 0.0) & (arrays["porosity_radial"] <= 1.0))
    assert arrays["porosity_radial"][0] > 0.5  # the half shell at the wall is loose


def test_a_tube_without_an_analysis_block_takes_the_radial_defaults():
    case = expand_cases(load_config("box: {tube: {diameter: 0.5, height: 1.0}}\n"))[0]
    assert case.params.analysis == RadialAnalysisConfig()
    assert case.wall_distances()[-1] == pytest.approx(2.5)


@pytest.mark.parametrize(("text", "expected"), [
    ("analysis: {window: {y: [0.1, 0.3]}}",
     (r"analysis\.window\.y: \[0\.1, 0\.3\] is not allowed: a key of the box's profile along "
      r"x, not for a tube, whose analysis keys are analysis\.radial\.spacing")),
    ("analysis: {n_points: 11}", r"analysis\.n_points: 11 is not allowed: a key of the box's"),
    ("analysis: {kind: plane}", r"analysis\.kind: 'plane' is not allowed: a key of the box's"),
    ("analysis: {window: {z: [0.1, 0.3]}}", r"analysis\.window\.z: .*analysis\.radial\.z"),
    ("analysis: {radial: {spacing: 0}}",
     r"analysis\.radial\.spacing: 0 is not allowed: a number > 0"),
    ("analysis: {radial: {spacing: 3}}",
     r"analysis\.radial\.spacing: 3\.0 is not allowed: at most the tube's radius .* = 2\.5"),
    ("analysis: {radial: {kind: plane}}",
     r"analysis\.radial\.kind: 'plane' is not allowed: one of surface, shell"),
    ("analysis: {radial: {bin_width: 0.1}}",
     (r"analysis\.radial\.bin_width: 0\.1 is not allowed: null unless analysis\.radial\.kind is "
     r"shell")),
    ("analysis: {radial: {z: [0.2, 1.5]}}",
     (r"analysis\.radial\.z: \[0\.2, 1\.5\] is not allowed: a range inside \[0, "
     r"box\.tube\.height = 1\]")),
    ("analysis: {radial: {z: [0.5, 0.2]}}", r"analysis\.radial\.z: .*lo < hi"),
    ("analysis: {radial: {dr: 0.1}}",
     r"analysis\.radial\.dr: unknown key; allowed keys: spacing"),
])
def test_a_tube_config_refuses_what_makes_no_sense_for_it_by_key_path(text, expected):
    with pytest.raises(ConfigError, match=expected):
        load_config(f"box: {{tube: {{diameter: 0.5, height: 1.0}}}}\n{text}\n")


def test_a_box_key_given_for_all_cases_is_refused_in_the_tube_case_by_name():
    with pytest.raises(ConfigError, match=r"analysis\.n_points: 11 is not allowed \(in cases\[1\], "
                                          r"a tube\)"):
        load_config("analysis: {n_points: 11}\ncases:\n  - {name: box}\n  - {name: tube, box: "
                    "{tube: {diameter: 0.5, height: 1.0}}}\n")
    cfg = load_config("cases:\n  - {name: box, analysis: {n_points: 11}}\n  - {name: tube, box: "
                      "{tube: {diameter: 0.5, height: 1.0}}}\n")
    box, tube = expand_cases(cfg)
    assert box.params.analysis.n_points == 11
    assert tube.params.analysis == RadialAnalysisConfig()


def test_a_box_refuses_the_radial_analysis_and_a_low_tube_its_default_window():
    with pytest.raises(ConfigError, match=r"analysis\.radial: .*for a tube only"):
        load_config("analysis: {radial: {spacing: 0.1}}\n")
    with pytest.raises(ConfigError, match=r"box\.tube\.height: 0\.8 is not allowed: a height "
                                          r"of at least 1.*analysis\.radial\.z"):
        load_config("box: {tube: {diameter: 0.5, height: 0.8}}\n")


@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="needs mpiexec (the mpich wheel)")
def test_same_tube_results_on_1_and_2_ranks(workdir, results):
    out = workdir / "n2.h5"
    run = subprocess.run([shutil.which("mpiexec"), "-n", "2", sys.executable, "-m",
                          "packbed.sweep", str(workdir / "tube.yaml"), "-o", str(out), "-q"],
                         capture_output=True, text=True, env=_env(), timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    assert result_differences(results, out) == []
    data = read_results(out)
    assert data["/run@attrs"]["n_ranks"] == 2
    assert set(data["/case_000/timing/rank"].tolist()) == {0, 1}


def test_plot_draws_a_tube_results_file_and_refuses_the_box_only_pictures(results, tmp_path,
                                                                          capsys):
    pytest.importorskip("matplotlib")
    from packbed import plot

    for extra in ([], ["--height"]):
        out = tmp_path / f"tube{len(extra)}.png"
        assert plot.main([str(results), "-o", str(out), *extra]) == plot.EXIT_OK
        assert out.stat().st_size > 0
    assert plot.main([str(results), "-o", str(tmp_path / "f.png"), "--fraction", "1"]) != 0
    assert "in a tube" in capsys.readouterr().err


def test_the_summary_gives_the_tube_window_porosity(results):
    cases = expand_cases(load_config(CONFIG))
    lines = sweep.summary_lines(read_results(results), cases)
    mean = read_results(results)["/case_000/window_porosity_mean"]
    assert lines[0].startswith(f"  case 0 (tube): mean porosity of the tube's window {mean:.4f} "
                               "+/- ")
    assert "z = 0.2 to 0.45" in lines[0]
    assert "analysis.radial.z" in lines[1]


def test_a_tube_mixture_stores_only_registered_tube_datasets_with_their_scales(tmp_path):
    """Every dataset of a binary tube case is a registered quantity of the tube's, with its unit
    and the scale of its last axis; the box's are absent."""
    from packbed import quantities

    text = CONFIG.replace("radii: [0.05]", "radii: [0.05, 0.03], fractions: [0.5, 0.5]")
    (tmp_path / "mix.yaml").write_text(text.replace("replicas: 3", "replicas: 2"))
    out = tmp_path / "mix.h5"
    assert sweep.main([str(tmp_path / "mix.yaml"), "-o", str(out), "-q"]) == sweep.EXIT_OK
    scales = {"replica", "wall_distance", "z"}
    with h5py.File(out, "r") as f:
        g = f["case_000"]
        seen = set()
        for group in (g, g["timing"]):
            for name, ds in group.items():
                if not isinstance(ds, h5py.Dataset) or name in scales:
                    continue
                base = name.rsplit("_", 1)[0] if name.endswith(("_mean", "_se", "_n")) else name
                q = quantities.quantity(base if base in quantities.QUANTITIES else name)
                seen.add(q.name)
                assert q.for_container("tube"), name
                scale = quantities.scaled_axis(q.name)
                if scale is not None:
                    last = [s.name.rsplit("/", 1)[-1] for s in ds.dims[ds.ndim - 1].values()]
                    assert last == [scale], name
        wanted = {q.name for q in quantities.QUANTITIES.values()
                  if q.in_results and q.stage not in ("case",) and q.for_container("tube")
                  and q.for_motion("quasistatic")}
        assert seen == wanted
        solid = g["solid_fraction_z_by_class"][()]
        assert solid.shape == (2, 2, g["z"].size)
        np.testing.assert_allclose(solid.sum(axis=1), 1.0 - g["porosity_z"][()], atol=1e-12)


def test_the_tube_core_porosity_and_wall_contact_density_of_a_rebuilt_packing():
    """core_porosity is the porosity of the cylinder 3 d clear of the wall in the window (here
    by the surface route: the radial surface porosity weighted by 2 pi rho, integrated), and
    tube_wall_contact_density counts the spheres whose wall gap is within the contact tolerance,
    centre in the window, per pi D (z1 - z0). A tube no wider than 6 d has no core (nan)."""
    from packbed.radial import surface_porosity

    text = CONFIG.replace("diameter: 0.4", "diameter: 0.8")
    cfg = load_config(text)
    case = expand_cases(cfg)[0]
    packing, arrays, _ = campaign.build_and_analyse(cfg, case, 0)
    tube = packing.spec.box
    core = 0.4 - 0.3  # 3 largest diameters (d = 0.1) clear of the wall
    rho = np.linspace(0.0, core, 2001)
    eps = surface_porosity(packing.centers, packing.radii, rho, axis=tube.axis,
                           tube_radius=0.4, z=(0.2, 0.45))
    weights = 2.0 * np.pi * rho
    integral = np.sum(0.5 * (eps[1:] * weights[1:] + eps[:-1] * weights[:-1]) * np.diff(rho))
    assert arrays["core_porosity"] == pytest.approx(integral / (np.pi * core**2), abs=2e-5)
    assert 0.3 < arrays["core_porosity"] < 0.6
    c, r = packing.centers, packing.radii
    gap = 0.4 - r - np.hypot(c[:, 0] - 0.4, c[:, 1] - 0.4)
    counted = (np.abs(gap) <= 1e-9 * 0.1) & (c[:, 2] >= 0.2) & (c[:, 2] < 0.45)
    assert np.count_nonzero(counted) > 10
    assert arrays["tube_wall_contact_density"] == pytest.approx(
        np.count_nonzero(counted) / (np.pi * 0.8 * 0.25), rel=1e-12)
    narrow = expand_cases(load_config(CONFIG))[0]
    assert np.isnan(campaign.build_and_analyse(load_config(CONFIG), narrow, 0)[1]["core_porosity"])


@pytest.mark.parametrize(("quantity", "figure"), [("bulk", "window_porosity"),
                                                   ("profile", "porosity_radial")])
def test_replicas_auto_in_a_tube_decides_on_the_window_or_the_radial_profile(
        tmp_path, capsys, quantity, figure):
    """replicas: auto in a tube: the standard error it stops on is the file's, of the window
    porosity (bulk) or the largest over the radial profile (profile); an earlier decision point
    missed the target or there was none; the packings are those of a fixed count."""
    target = {"bulk": 0.004, "profile": 0.016}[quantity]  # reached at 5 and 7 packings
    auto = CONFIG.replace("replicas: 3", f"replicas: {{auto: {{target_se: {target}, quantity: "
                          f"{quantity}, min: 3, batch: 2, max: 9}}}}")
    path = tmp_path / "auto.yaml"
    path.write_text(auto)
    assert sweep.main([str(path), "-o", str(tmp_path / "auto.h5")]) == sweep.EXIT_OK
    out = capsys.readouterr().out
    data = read_results(tmp_path / "auto.h5")
    attrs = data["/case_000@attrs"]
    n = int(attrs["replicas"])
    assert attrs["replicas_rule"] == "auto"
    assert attrs["target_quantity"] == quantity
    assert n == {"bulk": 5, "profile": 7}[quantity]  # after 1 and 2 decisions that missed
    # The profile's: every point but those within one largest diameter (0.1) of the axis, where
    # the cylinder's area goes to zero (its SE there is several times the target).
    points = (data["/case_000/wall_distance"] <= 2.0 - 1.0) if quantity == "profile" else 0
    assert attrs["target_figure"] == np.max(np.atleast_1d(data[f"/case_000/{figure}_se"])[points])
    if quantity == "profile":
        assert np.max(data[f"/case_000/{figure}_se"]) > 3.0 * target
    assert attrs["target_reached"] == (attrs["target_figure"] <= target)
    assert attrs["target_reached"]
    which = {"bulk": "the window porosity",
             "profile": "every point of the radial profile (but the innermost d)"}
    assert f"of {which[quantity]}: " in out
    if n > 3:  # the decision before this one missed the target
        earlier = np.max(np.atleast_1d(np.std(data[f"/case_000/{figure}"][:n - 2], axis=0,
                                              ddof=1) / np.sqrt(n - 2))[points])
        assert earlier > target
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text(CONFIG.replace("replicas: 3", f"replicas: {n}"))
    assert sweep.main([str(fixed), "-o", str(tmp_path / "fixed.h5"), "-q"]) == sweep.EXIT_OK
    other = read_results(tmp_path / "fixed.h5")
    for name in ("porosity_radial", "window_porosity", "core_porosity"):
        assert other[f"/case_000/{name}"].tobytes() == data[f"/case_000/{name}"].tobytes()


def test_a_plot_of_a_box_and_a_tube_says_which_dashes_are_which_and_rescales_to_the_core(
        tmp_path):
    """--reference-bulk rescales Mueller's curve to a tube's core porosity (its bulk clear of
    the wall), not its window porosity (wall layers in); a picture of a box case and a tube
    case labels both kinds of dashed line."""
    from packbed.plot import profile_figure
    from packbed.reference import mueller_porosity

    path = tmp_path / "mixed.yaml"
    path.write_text("base_seed: 3\nreplicas: 2\nsizes: {radii: [0.05]}\ncases:\n"
                    "  - {name: box, box: {lx: 0.7, ly: 0.7, height: 0.8}, "
                    "analysis: {n_points: 21}}\n"
                    "  - {name: tube, box: {tube: {diameter: 0.8, height: 1.0}}, "
                    "analysis: {radial: {spacing: 0.1}}}\n")
    out = tmp_path / "mixed.h5"
    assert sweep.main([str(path), "-o", str(out), "-q"]) == sweep.EXIT_OK
    data = read_results(out)
    core = float(data["/case_001/core_porosity_mean"])
    window = float(data["/case_001/window_porosity_mean"])
    assert np.isfinite(core)
    assert abs(core - window) > 1e-3  # the wall layers are in the window's figure
    ax = profile_figure(out, reference_bulk=True).axes[0]
    curves = {line.get_label(): line for line in ax.get_lines()}
    tube_curve = next(line for label, line in curves.items()
                      if label.startswith("Mueller (1992) at the bulk of") and "tube" in label)
    np.testing.assert_allclose(tube_curve.get_ydata(),
                               mueller_porosity(tube_curve.get_xdata(), bulk=core), atol=1e-15)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[-1] == ("dashed: bulk porosity of a box, window porosity (wall layers in) of "
                          "a tube")
    assert "(boxes), the tube wall (tubes)" in ax.get_title()


def test_a_tube_too_low_for_a_default_window_of_one_diameter_is_refused():
    """H = 9.01 d left a default window 0.01 d high, reported as a normal result (an outside
    try): the default window must be one largest diameter high, so H >= 10 d without z."""
    base = "box: {tube: {diameter: 0.8, height: %s}}\nsizes: {radii: [0.05]}\n"
    with pytest.raises(ConfigError, match=r"box\.tube\.height: 0\.901 is not allowed: a height "
                                          r"of at least 1: the default window"):
        load_config(base % "0.901")
    assert expand_cases(load_config(base % "1.0"))[0].tube_window() == pytest.approx((0.3, 0.4))
    load_config(base % "0.901" + "analysis: {radial: {z: [0.3, 0.31]}}\n")  # given: the user's
