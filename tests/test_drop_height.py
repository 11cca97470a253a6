"""scripts/drop_height.py on a small sweep of jobs/drop-height.yaml: its table is the file's."""

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "drop_height.py"
# The job's quasi-static case, two drop heights and the top release, few packings each.
KEEP = ("quasistatic", "h/d=0", "h/d=1", "top")
REPLICAS = 8


def _script():
    spec = importlib.util.spec_from_file_location("drop_height", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A results file of the job cut down to KEEP's cases and REPLICAS packings each."""
    tmp = tmp_path_factory.mktemp("drop-height")
    job = yaml.safe_load((ROOT / "jobs" / "drop-height.yaml").read_text())
    job["replicas"] = REPLICAS
    job["cases"] = [case for case in job["cases"] if case["name"] in KEEP]
    assert [case["name"] for case in job["cases"]] == list(KEEP)
    config = tmp / "drop-height.yaml"
    config.write_text(yaml.safe_dump(job))
    out = tmp / "drop-height.h5"
    done = subprocess.run([sys.executable, "-m", "packbed.sweep", str(config), "-o", str(out)],
                          capture_output=True, text=True, timeout=600, check=False, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    return out


def test_cases_read_from_the_file(results):
    cases, sweep = _script().read_cases(results)
    assert [c["label"] for c in cases] == list(KEEP)
    assert [c["motion"] for c in cases] == ["quasistatic", "inertial", "inertial", "inertial"]
    assert [c["release"] for c in cases] == [None, "above_bed", "above_bed", "top"]
    assert [c["h_over_d"] for c in cases] == [None, 0.0, pytest.approx(1.0), None]
    assert sweep["ranks"] == 1
    with h5py.File(results, "r") as f:
        for c, name in zip(cases, ("case_000", "case_001", "case_002", "case_003"), strict=True):
            g = f[name]
            assert c["figures"]["bulk_core"]["value"] == g["bulk_porosity_mean"][()]
            assert c["figures"]["bulk_core"]["se"] == g["bulk_porosity_se"][()]
            assert c["replicas"] == REPLICAS
            if c["motion"] == "inertial":
                assert c["impacts"] == g["n_impacts"][()].sum() / g["n_spheres"][()].sum()
                assert c["impacts"] > 1.0  # the inertial model's impacts, every sphere
            else:
                assert "n_impacts" not in g


def test_the_report_says_what_the_file_holds(results, tmp_path, monkeypatch):
    """Every bulk value of the table is the file's to its printed digits; the sentence's
    change is the difference of the first and last drop heights; the figure is drawn."""
    script = _script()
    monkeypatch.setattr(script, "FIGURE", tmp_path / "drop-height.png")
    cases, sweep = script.read_cases(results)
    text = script.render(cases, sweep, results)
    for c in cases:
        bulk = c["figures"]["bulk_core"]
        assert f"{bulk['value']:.4f} +/- {bulk['se']:.4f}" in text
    for name in ("bulk_core", "min1_value", "max1_value"):
        first, last = cases[1]["figures"][name], cases[2]["figures"][name]
        change = last["value"] - first["value"]
        assert (f"{script.TITLES[name]} changes by {change:+.4f} +/- "
                f"{math.hypot(first['se'], last['se']):.4f}") in text
    script._plot(cases)
    assert (tmp_path / "drop-height.png").stat().st_size > 1000


def test_a_results_file_of_another_config_is_refused(results, capsys):
    """The cut-down job is another sweep (its fingerprint differs): the report is not written
    from it, and the error says why."""
    script = _script()
    with pytest.raises(SystemExit) as exit_info:
        script.main(["--no-run", "--results", str(results)])
    assert exit_info.value.code == 2
    assert "is not a results file of jobs/drop-height.yaml" in capsys.readouterr().err
