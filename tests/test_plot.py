"""packbed.plot: pictures hold the file's numbers, are valid PNG/PDF; errors are one line."""

import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

from packbed import pack, sweep
from packbed.io import read_results
from packbed.plot import (
    MATPLOTLIB_MISSING,
    PlotError,
    height_figure,
    main,
    profile_figure,
    section_circles,
    section_figure,
)
from packbed.profiles import Window, porosity_profile
from packbed.reference import mueller_porosity

pytest.importorskip("matplotlib")

RADIUS = 0.05
DIAMETER = 2 * RADIUS
REPLICAS = 4
LABELS = ["K=0.0", "K=0.6"]
CONFIG = f"""\
replicas: {REPLICAS}
sizes: {{radii: [{RADIUS}]}}
adhesion: {{K: [0.0, 0.6]}}
analysis: {{n_points: 101, fold: FOLD, window: {{y: [0.2, 0.8]}}}}
output: {{save_particles: PARTICLES}}
"""
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A folded sweep with particles, the same sweep unfolded without, a binary packing file."""
    root = tmp_path_factory.mktemp("plot")
    paths = {}
    for name, fold, particles in (("results", "true", "true"), ("unfolded", "false", "false")):
        config = root / f"{name}.yaml"
        config.write_text(CONFIG.replace("FOLD", fold).replace("PARTICLES", particles))
        paths[name] = root / f"{name}.h5"
        assert sweep.main([str(config), "-o", str(paths[name]), "-q"]) == 0
    # Files of sweeps that stored no height profile: with and without particles.
    for name, source in (("legacy", "unfolded"), ("legacy_particles", "results")):
        paths[name] = root / f"{name}.h5"
        shutil.copy(paths[source], paths[name])
        with h5py.File(paths[name], "r+") as f:
            for case in ("case_000", "case_001"):
                for suffix in ("", "_mean", "_se", "_n"):
                    del f[f"{case}/porosity_z{suffix}"]
    paths["packing"] = root / "bed.h5"
    assert pack.main(["--radii", "0.05", "0.02", "--fractions", "0.7", "0.3", "--max-spheres",
                      "600", "--quiet", "-o", str(paths["packing"])]) == 0
    paths["text"] = root / "notes.h5"
    paths["text"].write_text("not HDF5\n")
    return paths


def _curves(ax):
    """The labelled lines (case curves, reference curves) of an axes, by label."""
    return {line.get_label(): line for line in ax.get_lines()
            if not line.get_label().startswith("_")}


def _vertices(collection) -> np.ndarray:
    return np.concatenate([path.vertices for path in collection.get_paths()])


def _contains_points(vertices, points) -> bool:
    gaps = np.abs(vertices[None, :, :] - points[:, None, :]).max(axis=2)
    return bool(np.all(gaps.min(axis=1) < 1e-12))


def test_importing_the_module_loads_no_matplotlib():
    code = "import sys, packbed.plot; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_main_writes_a_png_and_a_pdf(files, tmp_path, capsys):
    png, pdf = tmp_path / "fig.png", tmp_path / "fig.pdf"
    assert main([str(files["results"]), "-o", str(png), "--reference"]) == 0
    assert main([str(files["results"]), "-o", str(pdf)]) == 0
    assert png.read_bytes().startswith(PNG_MAGIC)
    assert pdf.read_bytes().startswith(b"%PDF")
    assert capsys.readouterr().out.splitlines() == [f"wrote {png}", f"wrote {pdf}"]


def test_one_curve_per_case_with_the_files_mean_se_band_and_bulk(files):
    data = read_results(files["results"])
    ax = profile_figure(files["results"]).axes[0]
    curves = _curves(ax)
    assert list(curves) == LABELS
    assert len(ax.collections) == len(LABELS)
    for index, (label, band) in enumerate(zip(LABELS, ax.collections, strict=True)):
        group = f"/case_{index:03d}"
        mean = data[f"{group}/porosity_folded_mean"]
        se = data[f"{group}/porosity_folded_se"]
        s = data[f"{group}/distance"] / DIAMETER
        line = curves[label]
        n = line.get_xdata().size
        np.testing.assert_array_equal(line.get_xdata(), s[:n])
        np.testing.assert_array_equal(line.get_ydata(), mean[:n])
        vertices = _vertices(band)
        assert _contains_points(vertices, np.column_stack((s[:n], mean[:n] - se[:n])))
        assert _contains_points(vertices, np.column_stack((s[:n], mean[:n] + se[:n])))
        (bulk,) = [ln for ln in ax.get_lines() if ln.get_label() == f"_bulk {label}"]
        assert bulk.get_linestyle() == "--"
        np.testing.assert_array_equal(bulk.get_ydata(), [data[f"{group}/bulk_porosity_mean"]] * 2)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == [f"{label} ({REPLICAS} packings)" for label in LABELS] + [
        "bulk porosity (dashed)"]


def test_distance_is_in_diameters_from_the_wall(files):
    ax = profile_figure(files["results"]).axes[0]
    k0 = _curves(ax)["K=0.0"]
    s, eps = k0.get_xdata(), k0.get_ydata()
    assert s[0] == 0.0
    assert abs(eps[0] - 1.0) < 1e-12  # a plane on the wall only touches spheres
    np.testing.assert_allclose(np.diff(s), 0.01 / DIAMETER, rtol=1e-9)
    assert ax.get_xlim() == (0.0, 5.0)
    assert "s/d" in ax.get_xlabel()
    assert "d = 0.1 L" in ax.get_xlabel()


def test_xmax_cuts_the_curves_just_past_it(files):
    ax = profile_figure(files["results"], xmax=2.0).axes[0]
    s = _curves(ax)["K=0.6"].get_xdata()
    assert s[-2] <= 2.0 <= s[-1] + 1e-12
    assert ax.get_xlim() == (0.0, 2.0)


def test_a_profile_folded_here_equals_the_one_the_sweep_stored(files):
    """Same seeds with fold: false: the curves come out bit-identical, and equal to a fold by
    hand (mean of x and lx - x over the packings, SE with ddof = 1)."""
    stored = _curves(profile_figure(files["results"]).axes[0])
    folded_here = profile_figure(files["unfolded"]).axes[0]
    data = read_results(files["unfolded"])
    for index, label in enumerate(LABELS):
        line = _curves(folded_here)[label]
        np.testing.assert_array_equal(line.get_xdata(), stored[label].get_xdata())
        np.testing.assert_array_equal(line.get_ydata(), stored[label].get_ydata())
        profiles = data[f"/case_{index:03d}/porosity"]
        n = line.get_xdata().size
        by_hand = 0.5 * (profiles[:, :n] + profiles[:, ::-1][:, :n])
        se = by_hand.std(axis=0, ddof=1) / np.sqrt(REPLICAS)
        np.testing.assert_allclose(line.get_ydata(), by_hand.mean(axis=0), rtol=0, atol=1e-14)
        band = _vertices(folded_here.collections[index])
        upper = np.column_stack((line.get_xdata(), by_hand.mean(axis=0) + se))
        gaps = np.abs(band[None] - upper[:, None]).max(axis=2).min(axis=1)
        assert np.all(gaps < 1e-12)


def test_reference_curves_are_muellers(files):
    data = read_results(files["results"])
    curves = _curves(profile_figure(files["results"], reference=True,
                                    reference_bulk=True).axes[0])
    flat = curves["Mueller (1992), flat wall"]
    assert flat.get_xdata()[-1] == 5.0
    np.testing.assert_allclose(flat.get_ydata(), mueller_porosity(flat.get_xdata()), atol=1e-15)
    for index, label in enumerate(LABELS):
        line = curves[f"Mueller (1992) at the bulk of {label}"]
        bulk = float(data[f"/case_{index:03d}/bulk_porosity_mean"])
        np.testing.assert_allclose(line.get_ydata(),
                                   mueller_porosity(line.get_xdata(), bulk=bulk), atol=1e-15)


def test_height_profile_is_the_mean_of_z_profiles_of_the_particles(files, tmp_path):
    data = read_results(files["results"])
    ax = height_figure(files["results"], cases=[1]).axes[0]
    (line,) = _curves(ax).values()
    assert line.get_label() == LABELS[1]
    z = line.get_xdata() * DIAMETER
    np.testing.assert_allclose(z, np.linspace(0.0, 1.0, 101), rtol=0, atol=1e-15)
    profiles = []
    for replica in range(REPLICAS):
        prefix = f"/case_001/particles/r{replica:06d}"
        (x0, x1), (y0, y1), _ = data["/case_001/window"][replica]
        profiles.append(porosity_profile(data[f"{prefix}/centers"], data[f"{prefix}/radii"],
                                         (1.0, 1.0, 1.0), z, axis="z",
                                         window=Window(x0=x0, x1=x1, y0=y0, y1=y1)))
    np.testing.assert_allclose(line.get_ydata(), np.mean(profiles, axis=0), rtol=0, atol=1e-14)
    assert abs(line.get_ydata()[0] - 1.0) < 1e-12  # the floor plane only touches spheres
    png = tmp_path / "height.png"
    assert main([str(files["results"]), "-o", str(png), "--height"]) == 0
    assert png.read_bytes().startswith(PNG_MAGIC)
    # a file without the stored profile: computed from its particles, the same curve
    (legacy,) = _curves(height_figure(files["legacy_particles"], cases=[1]).axes[0]).values()
    np.testing.assert_allclose(legacy.get_ydata(), line.get_ydata(), rtol=0, atol=1e-14)


def test_section_circles_are_the_plane_cuts_and_skip_tangent_spheres():
    y = np.array([0.5, 0.6875, 0.375, 0.75])  # binary fractions: exact differences
    centers = np.column_stack((np.zeros(4), y, np.ones(4)))
    cut, rho = section_circles(centers, np.array([0.25, 0.3125, 0.125, 0.25]), 0.5)
    np.testing.assert_array_equal(cut, [0, 1])  # the third and fourth only touch the plane
    np.testing.assert_array_equal(rho, [0.25, 0.25])


def _cut_by_plane(centers, radii, y):
    return [i for i, (c, r) in enumerate(zip(centers, radii, strict=True)) if abs(c[1] - y) < r]


def test_section_of_a_packing_file_draws_exactly_the_cut_spheres(files, tmp_path):
    data = read_results(files["packing"])
    centers, radii = data["/centers"], data["/radii"]
    ax = section_figure(files["packing"], y=0.37).axes[0]
    (discs,) = ax.collections
    cut = _cut_by_plane(centers, radii, 0.37)
    assert 0 < len(cut) < radii.size
    np.testing.assert_array_equal(discs.get_offsets(), centers[cut][:, [0, 2]])
    (walls,) = ax.get_lines()
    np.testing.assert_array_equal(walls.get_xdata(), [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(walls.get_ydata(), [1.0, 0.0, 0.0, 1.0])
    assert ax.get_aspect() == 1.0
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "class 0: r = 0.05 L", "class 1: r = 0.02 L"]
    pdf = tmp_path / "section.pdf"
    assert main([str(files["packing"]), "-o", str(pdf), "--section"]) == 0
    assert pdf.read_bytes().startswith(b"%PDF")


def test_section_of_a_saved_packing_in_a_results_file(files, tmp_path):
    data = read_results(files["results"])
    prefix = "/case_001/particles/r000002"
    ax = section_figure(files["results"], case=1, replica=2).axes[0]
    (discs,) = ax.collections
    cut = _cut_by_plane(data[f"{prefix}/centers"], data[f"{prefix}/radii"], 0.5)
    assert len(discs.get_offsets()) == len(cut) > 0
    png = tmp_path / "section.png"
    argv = [str(files["results"]), "-o", str(png), "--section", "--case", "1", "--replica", "2"]
    assert main(argv) == 0
    assert png.read_bytes().startswith(PNG_MAGIC)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["{missing}", "-o", "{out}"], "no such file"),
        (["{text}", "-o", "{out}"], "is not an HDF5 file"),
        (["{packing}", "-o", "{out}"], "is a packing file, not sweep results"),
        (["{results}", "-o", "{out}", "--case", "0", "7"], "unknown case 7"),
        (["{results}", "-o", "{out}", "--section", "--case", "2"], "unknown case 2"),
        (["{results}", "-o", "{out}", "--section", "--replica", "4"], "unknown replica 4"),
        (["{legacy}", "-o", "{out}", "--height"], "save_particles: true"),
        (["{unfolded}", "-o", "{out}", "--section"], "save_particles: true"),
        (["{packing}", "-o", "{out}", "--section", "--case", "0"], "apply to results files"),
        (["{packing}", "-o", "{out}", "--section", "--y", "2"], "outside the container"),
        (["{results}", "-o", "{out}", "--fraction", "1"], "has size fractions 0..0"),
        (["{results}", "-o", "{out}", "--y", "0.5"], "--y applies to section pictures only"),
        (["{results}", "-o", "{out}", "--height", "--xmax", "2"], "--xmax applies to profile"),
        (["{results}", "-o", "{out}", "--xmax", "0"], "xmax must be a positive"),
        (["{results}", "-o", "{out}.svg"], "must end in .png or .pdf"),
        (["{results}", "-o", "{existing}"], "exists (use --overwrite"),
    ],
)
def test_errors_exit_2_with_one_line_and_write_nothing(files, tmp_path, capsys, argv, message):
    out, existing = tmp_path / "fig.png", tmp_path / "old.png"
    existing.write_bytes(b"earlier picture")
    names = {**files, "missing": tmp_path / "none.h5", "out": out, "existing": existing}
    argv = [a.format(**names) for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.splitlines()) == 1
    assert captured.err.startswith("packbed.plot: error: ")
    assert message in captured.err
    assert not out.exists()
    assert existing.read_bytes() == b"earlier picture"


def test_missing_matplotlib_is_a_one_line_error(files, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    assert main([str(files["results"]), "-o", str(tmp_path / "fig.png")]) == 2
    assert capsys.readouterr().err == f"packbed.plot: error: {MATPLOTLIB_MISSING}\n"


@pytest.fixture(scope="module")
def mixture(tmp_path_factory):
    """A binary sweep (two size classes): its results file."""
    root = tmp_path_factory.mktemp("mixture")
    config = root / "mix.yaml"
    config.write_text("replicas: 3\nsizes: {radii: [0.05, 0.025], fractions: [0.7, 0.3]}\n"
                      "analysis: {n_points: 51}\n")
    out = root / "mix.h5"
    assert sweep.main([str(config), "-o", str(out), "-q"]) == 0
    return out


def test_height_by_class_draws_each_class_solid_fraction_and_the_window(mixture, files):
    data = read_results(mixture)
    fig = height_figure(mixture, by_class=True)
    ax = fig.axes[0]
    curves = [line for line in ax.get_lines() if line.get_linestyle() == "-"]
    mean = data["/case_000/solid_fraction_z_by_class_mean"]
    assert len(curves) == 2
    for j, line in enumerate(curves):
        np.testing.assert_array_equal(line.get_ydata(), mean[j])
        np.testing.assert_allclose(line.get_xdata(), data["/case_000/z"] / DIAMETER)
    # the classes' solid fractions add up to the solid fraction of the height profile
    np.testing.assert_allclose(mean.sum(axis=0), 1.0 - data["/case_000/porosity_z_mean"],
                               atol=1e-12)
    dotted = [line.get_xdata()[0] for line in ax.get_lines() if line.get_linestyle() == ":"]
    np.testing.assert_allclose(dotted, data["/case_000/window"][0, 2] / DIAMETER)
    with pytest.raises(PlotError, match="no height profile per size class"):
        height_figure(files["results"], by_class=True)


def _drawn_axes_and_legend(fig):
    """(axes, legend) window extents in inches after the layout, as savefig leaves them."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    legend = fig.legends[0] if fig.legends else fig.axes[0].get_legend()
    renderer = canvas.get_renderer()
    box, leg = fig.axes[0].get_window_extent(renderer), legend.get_window_extent(renderer)
    return [[v / fig.dpi for v in b.bounds] for b in (box, leg)]


def test_height_by_class_legend_leaves_the_axes_their_size(mixture):
    """The long legend entries (case, class, radius) go below the axes: the axes are as tall as
    those of the porosity picture beside its short legend, and wider, not squeezed by it."""
    (_, _, width, height), _ = _drawn_axes_and_legend(height_figure(mixture))
    (x, y, w, h), (lx, ly, lw, lh) = _drawn_axes_and_legend(height_figure(mixture, by_class=True))
    assert h == pytest.approx(height, rel=0.02)
    assert w > width
    assert ly + lh < y  # below the axes
    assert x <= lx
    assert lx + lw <= x + w
