"""scripts/reproduce_paper.py on a tiny subset: its numbers against a committed reference.

The subset (two Fig. 2 runs, 24 packings each, one rank) is rebuilt from its seeds, so a figure
moves only when the packings or the measurement change: it fails if any moves by more than its
committed SE. The report must be a rendering of the JSON the script wrote, number for number.
"""

import importlib.util
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from packbed.features import feature_estimates
from packbed.io import read_results

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "reproduce_paper.py"
REFERENCE = ROOT / "tests" / "data" / "report-tiny.json"
# The subset and the command that wrote REFERENCE (with --write-reference REFERENCE).
TINY = ["--only", "fig2,fig2-slab-0.01", "--replicas", "24", "--ranks", "1"]
NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _script():
    spec = importlib.util.spec_from_file_location("reproduce_paper", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)  # its dataclasses look their module up there
    spec.loader.exec_module(sys.modules[spec.name])
    return sys.modules[spec.name]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The script's outputs for the tiny subset: (runs dir, docs dir, reference numbers)."""
    tmp = tmp_path_factory.mktemp("report")
    out = subprocess.run(
        [sys.executable, str(SCRIPT), *TINY, "--out", str(tmp / "runs"), "--docs",
         str(tmp / "docs"), "--write-reference", str(tmp / "numbers.json")],
        capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stdout + out.stderr
    assert re.search(r"sweeps took [\d.]+ s on 1 rank\(s\) .*CPU", out.stdout)  # how long, on what
    return tmp / "runs", tmp / "docs", json.loads((tmp / "numbers.json").read_text())


def _close(new: float, old: float, se: float) -> bool:
    if math.isnan(old) or math.isnan(new):
        return math.isnan(old) and math.isnan(new)
    if math.isnan(se) or se == 0.0:
        return abs(new - old) <= 1e-12 * max(1.0, abs(old))
    return abs(new - old) <= se


def test_numbers_stay_within_their_se_of_the_reference(tiny):
    _, _, numbers = tiny
    reference = json.loads(REFERENCE.read_text())
    assert sorted(numbers) == sorted(reference)
    moved = [f"{key}: {numbers[key]['value']} vs {ref['value']} +/- {ref['se']}"
             for key, ref in reference.items()
             if not _close(numbers[key]["value"], ref["value"], ref["se"])]
    assert not moved, moved


def _check_rendering(md: Path, js: Path) -> None:
    """The report is the script's rendering of its JSON, and each of its numbers is in it."""
    report = json.loads(js.read_text())
    text = md.read_text()
    assert _script().render(report) == text
    in_json = set(NUMBER.findall(js.read_text()))
    for value in _numbers_of(report):
        in_json.update(NUMBER.findall(value))
    missing = sorted(set(NUMBER.findall(text)) - in_json)
    assert not missing, missing


def _numbers_of(obj):
    """Every string and number inside a JSON value, as text."""
    if isinstance(obj, dict):
        for value in obj.values():
            yield from _numbers_of(value)
    elif isinstance(obj, list):
        for value in obj:
            yield from _numbers_of(value)
    else:
        yield str(obj)


def test_the_regenerated_report_is_its_json(tiny):
    _, docs, _ = tiny
    _check_rendering(docs / "validation.md", docs / "validation.json")
    assert (docs / "validation" / "fig2-quasistatic.png").stat().st_size > 1000


def test_the_committed_report_is_its_json():
    _check_rendering(ROOT / "docs" / "validation.md", ROOT / "docs" / "validation.json")


def test_features_of_a_real_sweep(tiny):
    """On real packings: porosity 1 at the wall, the first minimum inside the first diameter,
    and the jackknife SE of a smooth figure (the minimum's value) close to the point SE there."""
    runs, _, _ = tiny
    data = read_results(runs / "fig2-quasistatic.h5")
    d = float(data["/case_000@attrs"]["diameter"])
    distance = data["/case_000/distance"]
    found = feature_estimates(distance, data["/case_000/porosity_folded"], diameter=d)
    assert found["wall"].value == 1.0
    assert 0.5 < found["min1_position"].value < 1.0
    at = int(np.argmin(np.abs(distance / d - found["min1_position"].value)))
    point_se = float(data["/case_000/porosity_folded_se"][at])
    assert found["min1_value"].se == pytest.approx(point_se, rel=0.5)
    assert found["bulk"].value == pytest.approx(float(data["/case_000/bulk_porosity_mean"]),
                                                abs=0.02)


def _case(label, k, bulk, *, window=(0.3, 0.6), top=1.0):
    """A case of the script's figures_of, with the few figures the tables below read."""
    figures = {name: {"value": bulk, "se": 0.001} for name in
               ("bulk_core", "min1_value", "min1_depth", "damping_length", "coordination")}
    return {"label": label, "K": k, "replicas": 4, "diameter": 0.1, "window_rule": "steady",
            "window_z": list(window), "bed_top": top, "figures": figures}


def test_height_and_readings_tables_follow_their_runs():
    """The height table is steady_height of the tall bed's window; a reading within its SE of
    0.23 can give it, one far above cannot, one of too few packings is not decided; the
    well-mixed bound cannot."""
    script = _script()
    runs = {"k-sweep-quasistatic": [_case("k-sweep: K=0.3", 0.3, 0.48, window=(0.5, 3.0),
                                          top=4.0)],
            "four-fraction-readings-quasistatic": [_case("near", 0.3, 0.2305),
                                                   _case("far", 0.3, 0.42),
                                                   _case("few", 0.3, 0.42)]}
    for case in runs["four-fraction-readings-quasistatic"][:2]:
        case["replicas"] = script.VERDICT_PACKINGS
    runs["four-fraction-readings-quasistatic"][2]["replicas"] = 2
    height = script.height_table(runs, "quasistatic")
    needed = script.steady_height(0.5, 1.0, 0.3, 0.1)
    assert height["rows"][0][5] == f"{needed:.4g}"
    verdicts = {row[0]: row[3] for row in script.conclusion_table(runs, "quasistatic")["rows"]}
    assert verdicts["well mixed, any K"] == "no"
    assert verdicts["four-fraction-readings: near"] == "yes"
    assert verdicts["four-fraction-readings: far"].startswith("no: +190.0 SE")
    # Two packings decide nothing, however many SEs away (their SE has one degree of freedom).
    assert verdicts["four-fraction-readings: few"].startswith("not decided (+190.0 SE from 2")
    assert any(name.startswith("filtration") for name in verdicts)


def test_a_run_merged_into_a_report_gives_the_report_made_in_one_go(tiny, tmp_path):
    """--merge: a report of one run, then the other merged in (both runs' results reused from
    the tiny fixture), has the one-go report's tables and names both invocations."""
    runs, docs, _ = tiny
    merged = tmp_path / "docs"
    for extra in (["--docs", str(merged)], ["--docs", str(merged), "--merge"]):
        only = "fig2" if "--merge" not in extra else "fig2-slab-0.01"
        out = subprocess.run(
            [sys.executable, str(SCRIPT), "--only", only, "--replicas", "24", "--ranks", "1",
             "--out", str(runs), *extra], capture_output=True, text=True, timeout=300,
            check=False)
        assert out.returncode == 0, out.stdout + out.stderr
    one_go = json.loads((docs / "validation.json").read_text())
    report = json.loads((merged / "validation.json").read_text())
    assert report["tables"] == one_go["tables"]
    assert report["runs"] == one_go["runs"]
    assert [m["runs"] for m in report["meta"]["merged"]] == [["fig2-slab-0.01-quasistatic"]]
    _check_rendering(merged / "validation.md", merged / "validation.json")
    assert "Merged in later by `python scripts/reproduce_paper.py --only fig2-slab-0.01" in (
        merged / "validation.md").read_text()


def test_merge_refuses_a_report_of_another_mode(tiny, tmp_path):
    runs, docs, _ = tiny
    (tmp_path / "validation.json").write_text((docs / "validation.json").read_text())
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "--only", "fig2", "--quick", "--ranks", "1", "--out",
         str(runs), "--docs", str(tmp_path), "--merge"], capture_output=True, text=True,
        timeout=300, check=False)
    assert out.returncode != 0
    assert "their replicas would differ" in out.stderr


def test_the_motion_table_says_which_model_comes_closer_beyond_the_se():
    """Side by side: a model nearer to the paper by more than 2 combined SEs is named; one
    nearer by less is not; a run under one model only says so."""
    script = _script()
    runs = {"fig2-quasistatic": [_case("fig2", 0.0, 0.416)],
            "fig2-inertial": [_case("fig2", 0.0, 0.398)],
            "fig4-quasistatic": [_case("fig4: K=0.0", 0.0, 0.2500),
                                 _case("fig4: K=0.3", 0.3, 0.3810)],
            "fig4-inertial": [_case("fig4: K=0.0", 0.0, 0.2510),
                              _case("fig4: K=0.3", 0.3, 0.3790)]}
    for case in runs["fig2-quasistatic"] + runs["fig2-inertial"]:
        case["figures"]["bulk_core"]["se"] = 0.002
    for case in (c for cases in runs.values() for c in cases):
        for _, _, name, _, _ in script.PAPER:
            case["figures"].setdefault(name, {"value": math.nan, "se": math.nan})
    assert script.motion_table(runs, ["quasistatic"]) is None
    table = script.motion_table(runs, ["quasistatic", "inertial"])
    verdict = {(row[0], row[1]): row[-1] for row in table["rows"]}
    bulk = script.TITLES["bulk_core"]
    assert verdict["fig2", bulk] == "quasistatic, by 0.018"  # 0.004 against 0.022, SE 0.0028
    assert verdict["fig4: K=0.0", bulk].startswith("neither")  # 0.001 apart, SE 0.0014
    assert verdict["fig4: K=0.3", bulk] == "neither: the same distance"
    assert verdict["four-fraction", bulk] == "no model gives it"
    del runs["fig4-inertial"]
    table = script.motion_table(runs, ["quasistatic", "inertial"])
    assert {(row[0], row[-1]) for row in table["rows"] if row[1] == bulk} >= {
        ("fig4: K=0.0", "only quasistatic gives it")}


def test_the_tubes_section_is_rendered_and_kept_by_a_regenerated_report(tmp_path):
    """scripts/tube_validation.py writes the report's "tubes" entry; render puts it before the
    figures, and main keeps it (earlier_tubes) when it writes the report again."""
    script = _script()
    report = json.loads((ROOT / "docs" / "validation.json").read_text())
    report["tubes"] = {"title": "Tubes (issue 14)", "lines": ["a line, 0.1234", "", "| a |"]}
    text = script.render(report)
    assert "\n## Tubes (issue 14)\n\na line, 0.1234\n\n| a |\n\n## Figures\n" in text
    (tmp_path / "validation.json").write_text(json.dumps(report))
    assert script.earlier_tubes(tmp_path) == report["tubes"]
    assert script.earlier_tubes(tmp_path / "elsewhere") is None
    del report["tubes"]
    assert "## Tubes" not in script.render(report)
