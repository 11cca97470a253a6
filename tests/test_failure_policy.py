"""A sweep's failure policy (on_failure: abort | record) with real engine failures.

The engine gives up on a sphere that has not come to rest within stopping.max_events_per_sphere
events. A budget of 4 is too small for a few spheres of a bed of 30 (they roll further), so with
the seeds below replicas 3 and 11 of 12 fail and the others are built: real failures, with no
mock, in the places a rare engine defect would appear.
"""

import importlib.util
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from packbed import campaign, parallel, plot, sweep
from packbed.config import ConfigError, expand_cases, load_config
from packbed.io import CheckpointStore, read_results, result_differences
from packbed.packing import DepositionError, PackingSpec, build_packing, report_hint

CONFIG = """\
replicas: 12
sizes: {radii: [0.05]}
stopping: {max_spheres: 30, max_events_per_sphere: 4}
analysis: {n_points: 51}
"""
FAILING = [3, 11]


def _main(*args) -> int:
    return sweep.main([str(a) for a in args])


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "fail.yaml"
    path.write_text(CONFIG)
    return path


def test_the_engine_names_the_sphere_and_its_position_when_the_budget_runs_out():
    cfg = load_config(CONFIG)
    case = expand_cases(cfg)[0]
    spec = case.packing_spec()
    assert spec.max_events_per_sphere == 4
    rng = np.random.default_rng(np.random.SeedSequence(campaign.seed_entropy(cfg, case, 3)))
    with pytest.raises(DepositionError) as info:
        build_packing(spec, rng)
    exc = info.value
    assert exc.sphere > 0
    assert len(exc.position) == 3
    assert all(math.isfinite(v) for v in exc.position)
    assert f"sphere {exc.sphere} (radius 0.05) did not come to rest within 4 events" in str(exc)
    assert "raise it" in report_hint(spec)
    assert "defect of the engine" in report_hint(PackingSpec())


@pytest.mark.parametrize("value", [0, -1, 2.5, True])
def test_an_event_budget_below_one_is_refused(value):
    with pytest.raises(ValueError, match="max_events_per_sphere"):
        PackingSpec(max_events_per_sphere=value)
    with pytest.raises(ConfigError, match=r"stopping\.max_events_per_sphere"):
        load_config(f"stopping: {{max_events_per_sphere: {str(value).lower()}}}")


def test_on_failure_accepts_only_abort_or_record():
    assert load_config("").on_failure == "abort"
    with pytest.raises(ConfigError, match=r"on_failure: 'skip' is not allowed: one of abort, "
                                          "record"):
        load_config("on_failure: skip")


def test_abort_ends_the_sweep_with_one_line_and_keeps_the_checkpoints(config, tmp_path, capfd):
    out = tmp_path / "fail.h5"
    assert _main(config, "-o", out) == sweep.EXIT_FAILED
    err = capfd.readouterr().err
    assert "replica 3 (seed [2016, 0, 3])" in err
    assert "Traceback" not in err
    assert "max_events_per_sphere = 4 is below its default" in err
    assert not out.exists()
    assert (0, 0) in set(CheckpointStore.for_output(out).keys())


def test_record_leaves_failures_out_of_every_statistic_and_stores_them(config, tmp_path, capfd):
    out = tmp_path / "fail.h5"
    assert _main(config, "-o", out, "--on-failure", "record") == sweep.EXIT_OK
    printed = capfd.readouterr()
    assert "WARNING: 2 of 12 packings failed (replicas 3, 11)" in printed.out
    assert "the window lies above the bed" in printed.out  # 30 spheres: under the floor margin
    assert "the bed is shallower than the floor margin" in printed.out
    assert printed.err.count("recorded and left out of the statistics") == 2
    data = read_results(out)
    g = "/case_000"
    assert data["/@attrs"]["on_failure"] == "record"
    assert data[f"{g}@attrs"]["n_failed"] == 2
    assert data[f"{g}@attrs"]["n_analysed"] == 10
    kept = [r for r in range(12) if r not in FAILING]
    assert data[f"{g}/replica"].tolist() == kept
    assert data[f"{g}/seed_entropy"][:, 2].tolist() == kept
    assert data[f"{g}/porosity"].shape[0] == 10
    np.testing.assert_allclose(data[f"{g}/porosity_mean"], data[f"{g}/porosity"].mean(axis=0),
                               rtol=1e-12)
    assert data[f"{g}/bulk_porosity_n"] == 10
    failures = {k.rsplit("/", 1)[1]: v for k, v in data.items() if k.startswith(f"{g}/failures/")}
    assert f"{g}/failures/timing/rank" in data  # run-dependent, left out of result_differences
    assert failures["replica"].tolist() == FAILING
    assert failures["seed_entropy"].tolist() == [[2016, 0, r] for r in FAILING]
    assert all("within 4 events" in e for e in failures["error"])
    assert np.all(failures["sphere"] > 0)
    assert np.all(np.isfinite(failures["last_position"]))
    # Each recorded failure is the one its seed gives: the stored position is the engine's.
    cfg = load_config(CONFIG)
    case = expand_cases(cfg)[0]
    for replica, sphere, position in zip(failures["replica"], failures["sphere"],
                                         failures["last_position"], strict=True):
        with pytest.raises(campaign.TaskError) as info:
            campaign.build_and_analyse(cfg, case, int(replica))
        assert info.value.sphere == sphere
        assert list(info.value.position) == position.tolist()
    # The analysed packings are those the same seeds give alone.
    for row, replica in enumerate(kept[:3]):
        arrays = campaign.build_and_analyse(cfg, case, replica)[1]
        assert data[f"{g}/porosity_z"][row].tobytes() == arrays["porosity_z"].tobytes()


def test_abort_then_resume_with_record_gives_what_record_gives_at_once(config, tmp_path):
    once, twice = tmp_path / "once.h5", tmp_path / "twice.h5"
    assert _main(config, "-o", once, "-q", "--on-failure", "record") == sweep.EXIT_OK
    assert _main(config, "-o", twice, "-q") == sweep.EXIT_FAILED
    assert _main(config, "-o", twice, "-q", "--resume", "--on-failure", "record") == sweep.EXIT_OK
    a, b = read_results(once), read_results(twice)
    for name in ("porosity", "bulk_porosity", "replica", "failures/replica",
                 "failures/last_position", "porosity_mean", "porosity_se"):
        assert a[f"/case_000/{name}"].tobytes() == b[f"/case_000/{name}"].tobytes(), name


def test_a_case_whose_every_packing_fails_is_written_with_its_failures_and_fails_the_run(
        tmp_path, capfd, monkeypatch):
    """Case 0 (one event per sphere) fails every packing, case 1 builds: the results file holds
    case 1's figures and case 0's failures, the summary says case 0 has no figure, and the run
    ends with EXIT_FAILED. A resume under abort of a store with recorded failures refuses."""
    config = tmp_path / "all.yaml"
    config.write_text(CONFIG.replace("max_events_per_sphere: 4", "max_events_per_sphere: [1, 30]")
                      .replace("replicas: 12", "replicas: 3"))
    out = tmp_path / "all.h5"
    assert _main(config, "-o", out, "--on-failure", "record") == sweep.EXIT_FAILED
    captured = capfd.readouterr()
    assert "all 3 packings failed: no figure" in captured.out
    assert ("packbed.sweep: error: case 0 (max_events_per_sphere=1): all 3 packings failed"
            in captured.err)
    data = read_results(out)
    assert data["/case_000/failures/replica"].tolist() == [0, 1, 2]
    assert "/case_000/porosity" not in data
    assert data["/case_001/porosity"].shape == (3, 51)
    assert not CheckpointStore.for_output(out).directory.exists()
    if importlib.util.find_spec("matplotlib") is not None:  # the plot draws case 1 alone
        assert plot.main([str(out), "-o", str(tmp_path / "p.png")]) == plot.EXIT_OK
        assert plot.main([str(out), "--case", "0", "-o", str(tmp_path / "q.png")]) == (
            plot.EXIT_USAGE)
        assert "all its packings failed, there is nothing to draw" in capfd.readouterr().err
    # Stopped after three packings under record, then resumed under abort: refused.
    stop_file, real, calls = tmp_path / "stop", campaign.build_and_analyse, [0]

    def build_and_analyse(*args, **kwargs):
        calls[0] += 1
        if calls[0] == 3:
            stop_file.touch()
        return real(*args, **kwargs)

    monkeypatch.setattr(campaign, "build_and_analyse", build_and_analyse)
    monkeypatch.setattr(sweep.StopSignals, "FILE_CHECK_SECONDS", 0.0)
    again = tmp_path / "again.h5"
    assert _main(config, "-o", again, "-q", "--on-failure", "record",
                 "--stop-file", stop_file) == sweep.EXIT_INTERRUPTED
    capfd.readouterr()
    assert _main(config, "-o", again, "-q", "--resume") == sweep.EXIT_FAILED
    err = capfd.readouterr().err
    assert "failed packing(s) recorded under on_failure: record" in err
    assert "--on-failure record" in err
    assert "Traceback" not in err


@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="needs mpiexec (the mpich wheel)")
def test_recorded_failures_are_the_same_on_one_and_two_ranks(config, tmp_path):
    env = {k: v for k, v in os.environ.items()
           if k not in parallel.LAUNCHER_VARIABLES}
    files, paths = [], []
    for ranks in (1, 2):
        out = tmp_path / f"r{ranks}.h5"
        paths.append(out)
        subprocess.run([shutil.which("mpiexec"), "-n", str(ranks), sys.executable, "-m",
                        "packbed.sweep", str(config), "-o", str(out), "-q",
                        "--on-failure", "record"], check=True, env=env, timeout=300,
                       capture_output=True)
        files.append(read_results(out))
    a, b = files
    for name in ("porosity", "replica", "failures/replica", "failures/error",
                 "failures/last_position", "bulk_porosity_mean"):
        assert np.array_equal(a[f"/case_000/{name}"], b[f"/case_000/{name}"]), name
    assert sorted(set(b["/case_000/timing/rank"])
                  | set(b["/case_000/failures/timing/rank"])) == [0, 1]
    assert result_differences(*paths) == []


def test_dry_run_goes_past_a_failed_pilot_under_record(config, capsys):
    assert _main(config, "--dry-run") == sweep.EXIT_FAILED  # abort: the pilot's failure ends it
    assert "a pilot packing of --dry-run failed (1 of 4): " in capsys.readouterr().err
    assert _main(config, "--dry-run", "--on-failure", "record") == sweep.EXIT_OK
    assert "12 packings" in capsys.readouterr().out


def test_a_given_window_above_the_bed_is_said_to_be_given(tmp_path, capfd):
    """The warning names the cause: a window from the config that starts above the bed, not a
    bed shallower than the floor margin (the default window's cause)."""
    path = tmp_path / "given.yaml"
    path.write_text("replicas: 2\nsizes: {radii: [0.05]}\nstopping: {max_spheres: 30}\n"
                    "analysis: {n_points: 51, window: {z: [0.5, 0.6]}}\n")
    assert _main(path, "-o", tmp_path / "given.h5") == sweep.EXIT_OK
    out = capfd.readouterr().out
    assert "the window lies above the bed" in out
    assert "the window given starts above it" in out
    assert "shallower than the floor margin" not in out
