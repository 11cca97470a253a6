"""length_unit: the name of L in the results file's units, the summary and the plot labels."""

import h5py
import pytest

from packbed import sweep
from packbed.config import expand_cases, load_config
from packbed.io import read_results, result_differences

CONFIG = """\
LENGTH
replicas: 3
box: {lx: 20, ly: 20, height: 10}
sizes: {radii: [0.8, 0.4], fractions: [0.5, 0.5]}
analysis: {n_points: 41}
output: {save_particles: true}
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    directory = tmp_path_factory.mktemp("unit")
    out = {}
    for name, line in (("L", ""), ("mm", "length_unit: mm")):
        config = directory / f"{name}.yaml"
        config.write_text(CONFIG.replace("LENGTH", line))
        out[name] = directory / f"{name}.h5"
        assert sweep.main([str(config), "-o", str(out[name]), "-q"]) == sweep.EXIT_OK
    return out


def test_the_results_file_names_the_unit_and_holds_the_same_numbers(files, capsys):
    plain, mm = read_results(files["L"]), read_results(files["mm"])
    assert plain["/@attrs"]["length_unit"] == "L"
    assert mm["/@attrs"]["length_unit"] == "mm"
    # Only the config text, the fingerprint and the units attributes differ.
    assert set(result_differences(files["L"], files["mm"])) == {"/@attrs", "/config_yaml"}

    with h5py.File(files["mm"]) as f, h5py.File(files["L"]) as g:
        for name, unit in (("case_000/x", "mm"), ("case_000/solid_volume", "mm3"),
                           ("case_000/wall_contact_density", "mm-2"),
                           ("case_000/parameters/box/lx", "mm"),
                           ("case_000/parameters/stopping/max_solid_volume", "mm3"),
                           ("case_000/particles/r000000/centers", "mm"),
                           ("case_000/porosity", "1")):
            assert f[name].attrs["units"] == unit, name
            assert g[name].attrs["units"] == unit.replace("mm", "L"), name


def test_the_summary_gives_the_window_in_the_unit(files):
    data = read_results(files["mm"])
    cases = expand_cases(load_config(data["/config_yaml"]))
    (line,) = [s for s in sweep.summary_lines(data, cases) if "porosity" in s and "z = " in s]
    assert line.endswith(" mm")


def test_plot_labels_use_the_unit(files):
    pytest.importorskip("matplotlib")
    from packbed.plot import height_figure, profile_figure, section_figure

    for unit in ("L", "mm"):
        texts = [profile_figure(files[unit]).axes[0].get_xlabel(),
                 height_figure(files[unit]).axes[0].get_xlabel(),
                 section_figure(files[unit]).axes[0].get_xlabel()]
        assert f"d = 1.6 {unit}," in texts[0]
        assert f"d = 1.6 {unit}," in texts[1]
        assert texts[2] == f"x [{unit}]"
        fig = height_figure(files[unit], by_class=True)
        (legend,) = fig.legends  # the by-class legend is the figure's, below the axes
        assert any(f"r = 0.4 {unit}" in t.get_text() for t in legend.get_texts())
