"""The benchmark prints one JSON line per case with the fields issue 2 asks for."""

import json

import pytest

from packbed import bench


def test_one_case_prints_its_figures(capsys):
    assert bench.main(["--case", "mono-1e4", "--repeat", "2"]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    figures = json.loads(line)
    for key in ("case", "n_spheres", "seconds", "spheres_per_s", "peak_rss_mb"):
        assert key in figures
    assert figures["case"] == "mono-1e4"
    assert figures["repeats"] == 2
    assert 5_000 < figures["n_spheres"] < 15_000
    assert figures["spheres_per_s"] == pytest.approx(
        figures["n_spheres"] / figures["seconds"], rel=0.01)
    assert figures["spheres_per_s_best"] >= figures["spheres_per_s"]


def test_repeat_must_be_positive(capsys):
    with pytest.raises(SystemExit) as stop:
        bench.main(["--case", "mono", "--repeat", "0"])
    assert stop.value.code == 2
    assert "--repeat must be at least 1" in capsys.readouterr().err
