"""replicas: auto: the config block, batch-by-batch decisions, the results file, resume, and
resuming a store whose config only asks for other replica counts."""

import dataclasses
import math
import os
import signal

import numpy as np
import pytest

from packbed import campaign, replicas, sweep
from packbed.config import (
    AutoReplicasConfig,
    ConfigError,
    case_parameters,
    config_fingerprint,
    expand_cases,
    load_config,
    packing_fingerprints,
)
from packbed.io import CheckpointStore, read_results, result_differences
from packbed.stats import summarize

AUTO = """\
name: a
replicas: {auto: {target_se: 0.004, min: 4, batch: 3, max: 20}}
adhesion: {K: [0.0, 0.5]}
analysis: {n_points: 21}
"""


def run(*argv):
    return sweep.main([str(a) for a in argv])


@pytest.fixture
def auto_config(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_text(AUTO)
    return path


def test_the_auto_block_is_validated_and_recorded_as_parameters():
    (case,) = expand_cases(load_config("replicas: {auto: {target_se: 0.001, batch: 16}}"))
    assert case.auto == AutoReplicasConfig(target_se=0.001, quantity="bulk", min=8, max=2000,
                                           batch=16)
    assert case.replicas == 2000  # the most it may build
    assert case.auto.counts()[:3] == [8, 24, 40]
    assert case.auto.counts()[-2:] == [1992, 2000]
    assert AutoReplicasConfig(target_se=1.0, min=3, max=10, batch=4).counts() == [3, 7, 10]
    params = {p: v for p, v, _ in case_parameters(case)}
    assert params["replicas.auto.target_se"] == 0.001
    assert params["replicas.auto.quantity"] == "bulk"
    assert "replicas" not in params
    (fixed,) = expand_cases(load_config("replicas: 5"))
    assert fixed.auto is None
    assert fixed.replicas == 5


@pytest.mark.parametrize(("text", "expected"), [
    ("replicas: auto", ["replicas", "'auto'", "an integer >= 1, or {auto: {target_se"]),
    ("replicas: {auto: {}}", ["replicas.auto.target_se", "missing"]),
    ("replicas: {auto: {target_se: 0}}", ["replicas.auto.target_se", "a number > 0"]),
    ("replicas: {auto: {target_se: 0.1, quantity: all}}",
     ["replicas.auto.quantity", "one of bulk, profile, both"]),
    ("replicas: {auto: {target_se: 0.1, min: 1}}", ["replicas.auto.min", "an integer >= 2"]),
    ("replicas: {auto: {target_se: 0.1, min: 10, max: 5}}",
     ["replicas.auto.min", "10", "at most max = 5"]),
    ("replicas: {auto: {target_se: 0.1, batches: 2}}",
     ["replicas.auto.batches", "unknown key", "did you mean batch?"]),
    ("replicas: {auto: {target_se: 0.1}, max: 3}", ["replicas.max", "unknown key", "auto"]),
    ("replicas: {auto: {target_se: [0.1, 0.2]}}", ["replicas.auto.target_se", "cannot be a list"]),
    ("length_unit: ''", ["length_unit", "a unit name of 1 to 16 characters"]),
    ("length_unit: 'milli metre'", ["length_unit", "without spaces"]),
])
def test_a_bad_auto_block_or_unit_is_one_line_naming_the_key(text, expected):
    with pytest.raises(ConfigError) as info:
        load_config(text)
    message = str(info.value)
    assert "\n" not in message
    for part in expected:
        assert part in message, (part, message)


def test_packing_fingerprints_ignore_replicas_but_not_what_makes_a_packing():
    base = packing_fingerprints(load_config("adhesion: {K: [0, 0.3]}\nreplicas: 4"))
    more = packing_fingerprints(load_config(
        "adhesion: {K: [0, 0.3]}\nreplicas: {auto: {target_se: 0.01}}"))
    appended = packing_fingerprints(load_config("adhesion: {K: [0, 0.3, 0.6]}\nreplicas: 9"))
    other = packing_fingerprints(load_config("adhesion: {K: [0, 0.31]}\nreplicas: 4"))
    assert base == more
    assert appended["sweep"] == base["sweep"]
    assert appended["cases"][:2] == base["cases"]
    assert other["cases"][0] == base["cases"][0] != base["cases"][1] != other["cases"][1]
    seeded = packing_fingerprints(dataclasses.replace(load_config("replicas: 4"), base_seed=1))
    assert seeded["sweep"] != packing_fingerprints(load_config("replicas: 4"))["sweep"]
    assert (config_fingerprint(load_config("replicas: 4"))
            != config_fingerprint(load_config("replicas: 5")))


def _figure_after(cfg, case, n):
    """The decision figure over packings 0..n-1, each built on its own (not by the sweep)."""
    rows = [campaign.build_and_analyse(cfg, case, r)[1] for r in range(n)]
    return replicas.target_figure(case, {k: np.stack([a[k] for a in rows])
                                         for k in replicas.target_arrays(case)})


def test_each_case_stops_at_the_first_decision_that_reaches_its_target(tmp_path, auto_config,
                                                                       capsys):
    out = tmp_path / "a.h5"
    assert run(auto_config, "-o", out) == sweep.EXIT_OK
    captured = capsys.readouterr()
    data = read_results(out)
    cfg = load_config(AUTO)
    reached_any = False
    for case in expand_cases(cfg):
        g = f"/case_{case.index:03d}"
        attrs = data[f"{g}@attrs"]
        n = int(attrs["replicas"])
        assert attrs["replicas_rule"] == "auto"
        assert attrs["target_se"] == 0.004
        assert attrs["target_quantity"] == "bulk"
        assert n in case.auto.counts()
        assert data[f"{g}/bulk_porosity"].shape == (n,)
        assert data[f"{g}/seed_entropy"][:, 2].tolist() == list(range(n))
        assert attrs["target_figure"] == data[f"{g}/bulk_porosity_se"]
        # Every earlier decision point missed the target; the last one met it, or is max.
        for earlier in case.auto.counts()[:case.auto.counts().index(n)]:
            assert _figure_after(cfg, case, earlier) > 0.004
        if attrs["target_reached"]:
            reached_any = True
            assert data[f"{g}/bulk_porosity_se"] <= 0.004
            assert f"0.004 of the bulk porosity: reached, with {n} packings" in captured.out
        else:
            assert n == case.auto.max
            assert data[f"{g}/bulk_porosity_se"] > 0.004
            assert "NOT reached: the most packings allowed (max 20) were built" in captured.out
    assert reached_any
    assert data["/@attrs"]["n_packings"] == sum(
        int(data[f"/case_{i:03d}@attrs"]["replicas"]) for i in (0, 1))
    assert "packings to begin with" in captured.err
    # The same packings and figures as a fixed number of replicas equal to those reached.
    counts = [int(data[f"/case_{i:03d}@attrs"]["replicas"]) for i in (0, 1)]
    fixed = tmp_path / "f.yaml"
    fixed.write_text(f"analysis: {{n_points: 21}}\ncases:\n"
                     f"  - {{name: a, adhesion: {{K: [0.0]}}, replicas: {counts[0]}}}\n"
                     f"  - {{name: a, adhesion: {{K: [0.5]}}, replicas: {counts[1]}}}\n")
    assert run(fixed, "-o", tmp_path / "f.h5", "-q") == sweep.EXIT_OK
    other = read_results(tmp_path / "f.h5")
    for g in ("/case_000", "/case_001"):
        for name in ("porosity", "bulk_porosity", "window", "porosity_z"):
            assert other[f"{g}/{name}"].tobytes() == data[f"{g}/{name}"].tobytes()
        assert other[f"{g}@attrs"]["replicas_rule"] == "fixed"


def test_the_profile_target_is_every_point_of_the_x_profile(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("replicas: {auto: {target_se: 0.02, quantity: profile, min: 3, batch: 3, "
                    "max: 12}}\nanalysis: {n_points: 21}\n")
    assert run(path, "-o", tmp_path / "p.h5", "-q") == sweep.EXIT_OK
    data = read_results(tmp_path / "p.h5")
    attrs = data["/case_000@attrs"]
    assert attrs["target_figure"] == np.max(data["/case_000/porosity_se"])
    n = int(attrs["replicas"])
    assert attrs["target_reached"] == (np.max(data["/case_000/porosity_se"]) <= 0.02)
    assert (n == 12) or attrs["target_reached"]
    if n > 3:
        earlier = summarize(data["/case_000/porosity"][:n - 3]).sem
        assert np.max(earlier) > 0.02 or n == 12


def _signal_self_during(monkeypatch, calls):
    """Make analyse() ask this process to stop (SIGTERM) at the given call numbers."""
    real = campaign.analyse
    count = [0]

    def analyse(case, packing, pairs=None):
        count[0] += 1
        if count[0] in calls:
            os.kill(os.getpid(), signal.SIGTERM)
        return real(case, packing, pairs)

    monkeypatch.setattr(campaign, "analyse", analyse)


@pytest.mark.parametrize("stop_at", [3, 11])  # in the first batch; in a later one
def test_a_stopped_auto_sweep_resumes_to_the_uninterrupted_file(tmp_path, auto_config, capsys,
                                                               monkeypatch, stop_at):
    reference = tmp_path / "ref.h5"
    assert run(auto_config, "-o", reference, "-q") == sweep.EXIT_OK
    out = tmp_path / "a.h5"
    with monkeypatch.context() as m:
        _signal_self_during(m, {stop_at})
        assert run(auto_config, "-o", out, "-q") == sweep.EXIT_INTERRUPTED
    assert "packings so far saved" in capsys.readouterr().err
    saved = len(CheckpointStore.for_output(out).keys())
    assert saved == stop_at
    assert run(auto_config, "-o", out, "--resume") == sweep.EXIT_OK
    assert f"resuming: {saved} of up to 40 packings found" in capsys.readouterr().err
    assert result_differences(reference, out) == []


def test_resume_keeps_the_packings_when_only_the_replicas_grow_or_cases_are_appended(
        tmp_path, capsys, monkeypatch):
    config = tmp_path / "r.yaml"
    config.write_text("adhesion: {K: [0.0]}\nreplicas: 4\nanalysis: {n_points: 21}\n")
    out = tmp_path / "r.h5"
    with monkeypatch.context() as m:
        _signal_self_during(m, {3})
        assert run(config, "-o", out, "-q") == sweep.EXIT_INTERRUPTED
    # A different case is refused; more replicas and an appended case are accepted.
    config.write_text("adhesion: {K: [0.1]}\nreplicas: 6\nanalysis: {n_points: 21}\n")
    assert run(config, "-o", out, "--resume") == sweep.EXIT_USAGE
    assert ("holds checkpoints of a different config (case 0.adhesion.K: 0.0 -> 0.1; "
            'case 0.label: "K=0.0" -> "K=0.1"; case 0.replicas: 4 -> 6): use --overwrite'
            in capsys.readouterr().err)
    grown = "adhesion: {K: [0.0, 0.5]}\nreplicas: 6\nanalysis: {n_points: 21}\n"
    config.write_text(grown)
    assert run(config, "-o", out, "--resume", "-q") == sweep.EXIT_OK
    data = read_results(out)
    assert data["/case_000/timing/session"].tolist() == [0, 0, 0, 1, 1, 1]
    fresh = tmp_path / "fresh.yaml"
    fresh.write_text(grown)
    assert run(fresh, "-o", tmp_path / "fresh.h5", "-q") == sweep.EXIT_OK
    assert result_differences(tmp_path / "fresh.h5", out) == []
    # The note says what was kept.
    with monkeypatch.context() as m:
        _signal_self_during(m, {2})
        assert run(config, "-o", tmp_path / "s.h5", "-q") == sweep.EXIT_INTERRUPTED
    config.write_text("adhesion: {K: [0.0, 0.5]}\nreplicas: 3\nanalysis: {n_points: 21}\n")
    capsys.readouterr()
    assert run(config, "-o", tmp_path / "s.h5", "--resume", "-q") == sweep.EXIT_OK
    assert read_results(tmp_path / "s.h5")["/@attrs"]["n_packings"] == 6
    with monkeypatch.context() as m:
        _signal_self_during(m, {2})
        assert run(config, "-o", tmp_path / "u.h5", "-q") == sweep.EXIT_INTERRUPTED
    config.write_text("adhesion: {K: [0.0, 0.5]}\nreplicas: 5\nanalysis: {n_points: 21}\n")
    assert run(config, "-o", tmp_path / "u.h5", "--resume") == sweep.EXIT_OK
    assert "differs from the checkpoints' only in its replicas" in capsys.readouterr().err


def test_dry_run_expects_replicas_from_a_pilot_and_times_the_cases_here(tmp_path, auto_config,
                                                                       capsys):
    assert run(auto_config, "--dry-run", "--ranks", "3") == sweep.EXIT_OK
    out = capsys.readouterr().out
    cfg = load_config(AUTO)
    unreachable = 0
    for case in expand_cases(cfg):
        figure = _figure_after(cfg, case, 4)
        expected = replicas.expected_replicas(case, 4, figure)
        assert (f"over a pilot of 4 packings, so about {expected} packings expected"
                in out)
        if 4 * (figure / 0.004) ** 2 > 20:
            unreachable += 1
            assert (f"WARNING: the target is not expected within max = 20 packings: it needs "
                    f"about {math.ceil(4 * (figure / 0.004) ** 2):,}, and max packings are "
                    f"expected to give {figure * math.sqrt(4 / 20):.3g}") in out
    assert out.count("not expected within max") == unreachable
    assert "calibrated on this machine from 8 pilot packing(s)" in out
    assert "on 3 rank(s) about" in out
    assert list(tmp_path.iterdir()) == [auto_config]
    with pytest.raises(SystemExit) as info:
        run(auto_config, "--ranks", "2")
    assert info.value.code == sweep.EXIT_USAGE
    assert "--ranks N" in capsys.readouterr().err


def test_expected_replicas_follow_one_over_sqrt_n():
    (case,) = expand_cases(load_config(
        "replicas: {auto: {target_se: 0.001, min: 8, batch: 8, max: 100}}"))
    assert replicas.expected_replicas(case, 8, 0.001) == 8
    assert replicas.expected_replicas(case, 8, 0.002) == 32  # 4 times as many
    assert replicas.expected_replicas(case, 8, 0.0021) == 40  # 35.3, up to the next decision
    assert replicas.expected_replicas(case, 8, 0.01) == 100  # capped at max
    assert replicas.expected_replicas(case, 8, float("nan")) == 100
