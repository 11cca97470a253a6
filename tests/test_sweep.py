"""The sweep on one process: seeds, the results file, refusals, signals and resume, errors."""

import dataclasses
import os
import signal

import numpy as np
import pytest

from packbed import analysis, campaign, parallel, sweep
from packbed.check import CheckReport
from packbed.config import DEFAULT_CONFIG_YAML, expand_cases, load_config
from packbed.io import CheckpointStore, read_results, result_differences
from packbed.packing import build_packing
from packbed.profiles import Window, porosity_profile

CONFIG = """\
name: t
replicas: 4
adhesion: {K: [0.0, 0.5]}
analysis: {n_points: 21}
"""


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text(CONFIG)
    return path


def run(*argv):
    return sweep.main([str(a) for a in argv])


def test_the_serial_context_is_used_without_a_launcher(monkeypatch):
    for name in parallel.LAUNCHER_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    ctx = parallel.start()
    assert (ctx.rank, ctx.size, ctx.comm) == (0, 1, None)
    assert parallel.start(use_mpi=False).comm is None


def test_each_packing_has_its_own_seed():
    cfg = load_config(CONFIG)
    case0, case1 = expand_cases(cfg)
    a = campaign.build_and_analyse(cfg, case0, 1)
    b = campaign.build_and_analyse(cfg, case0, 1)
    c = campaign.build_and_analyse(cfg, case0, 2)
    np.testing.assert_array_equal(a[0].centers, b[0].centers)
    assert a[1]["porosity_bands"].tobytes() == b[1]["porosity_bands"].tobytes()
    assert a[0].n_spheres != c[0].n_spheres or not np.array_equal(a[0].centers, c[0].centers)
    rng = np.random.default_rng(np.random.SeedSequence([2016, 1, 3]))
    direct = build_packing(case1.packing_spec(), rng)
    np.testing.assert_array_equal(campaign.build_and_analyse(cfg, case1, 3)[0].centers,
                                  direct.centers)


def test_cost_estimates_rank_bigger_and_denser_beds_first():
    def estimate(text):
        return analysis.estimate_spheres(expand_cases(load_config(text))[0])

    mono = estimate("sizes: {radii: [0.05]}")
    assert 800 < mono < 1500  # about 0.58 / (4/3 pi 0.05^3) = 1108
    assert estimate("sizes: {radii: [0.025]}") == pytest.approx(8 * mono, rel=1e-3)
    assert estimate("adhesion: {K: 1}") < 0.3 * mono
    assert estimate("stopping: {max_spheres: 100}") == 100
    assert estimate("sizes: {radii: [0.05, 0.005], fractions: [0.76, 0.24]}") > 100 * mono


def test_a_serial_run_writes_a_complete_self_describing_file(tmp_path, config, capsys):
    out = tmp_path / "t.h5"
    assert run(config, "-o", out) == sweep.EXIT_OK
    assert not (tmp_path / "t.h5.partial").exists()
    assert "bulk porosity" in capsys.readouterr().out
    d = read_results(out)
    assert d["/@attrs"]["schema"] == "packbed.sweep"
    assert d["/config_yaml"] == CONFIG
    assert d["/run@attrs"]["n_ranks"] == 1
    assert d["/run@attrs"]["command"].startswith("python -m packbed.sweep ")
    for index, k in enumerate((0.0, 0.5)):
        g = f"/case_{index:03d}"
        assert d[f"{g}/parameters/adhesion/K"] == k
        assert d[f"{g}@attrs"]["label"] == f"t: K={k}"
        por = d[f"{g}/porosity"]
        assert por.shape == (4, 21)
        np.testing.assert_allclose(por[:, 0], 1.0, atol=1e-12)  # the wall plane only touches
        np.testing.assert_array_equal(d[f"{g}/x"], np.linspace(0.0, 1.0, 21))
        np.testing.assert_array_equal(d[f"{g}/distance"], np.linspace(0.0, 0.5, 11))
        np.testing.assert_allclose(d[f"{g}/porosity_folded"],
                                   0.5 * (por[:, :11] + por[:, ::-1][:, :11]))
        bulk = d[f"{g}/bulk_porosity"]
        assert d[f"{g}/bulk_porosity_mean"] == pytest.approx(bulk.mean(), rel=1e-14)
        assert d[f"{g}/bulk_porosity_se"] == pytest.approx(bulk.std(ddof=1) / 2.0, rel=1e-12)
        assert d[f"{g}/bulk_porosity_n"] == 4
        assert d[f"{g}/seed_entropy"].tolist() == [[2016, index, r] for r in range(4)]
        n = d[f"{g}/n_spheres"]
        np.testing.assert_array_equal(d[f"{g}/n_by_class"][:, 0], n)
        np.testing.assert_array_equal(d[f"{g}/n_bottom"] + d[f"{g}/n_stuck"]
                                      + d[f"{g}/n_rested"], n)
        assert (d[f"{g}/n_stuck"] > 0).all() == (k > 0)
        assert d[f"{g}/timing/build_seconds"].shape == (4,)
        # structure figures: the height profile starts at the floor, where spheres only touch
        np.testing.assert_array_equal(d[f"{g}/z"], np.linspace(0.0, 1.0, 21))
        assert d[f"{g}/porosity_z"].shape == (4, 21)
        np.testing.assert_allclose(d[f"{g}/porosity_z"][:, 0], 1.0, atol=1e-12)
        assert d[f"{g}/porosity_z_mean"].shape == (21,)
        np.testing.assert_allclose(d[f"{g}/stuck_fraction"], d[f"{g}/n_stuck"] / n, rtol=1e-15)
        np.testing.assert_allclose(d[f"{g}/rested_fraction"], d[f"{g}/n_rested"] / n, rtol=1e-15)
        assert d[f"{g}/wall_contact_density"].shape == (4, 4)
        assert d[f"{g}/wall"].tolist() == ["x0", "x1", "y0", "y1"]
        assert d[f"{g}/wall_contact_density_mean"].shape == (4,)
        assert d[f"{g}/mean_coordination_n"] == 4
    assert 0.38 < d["/case_000/bulk_porosity_mean"] < 0.46  # the paper's 0.42 (4 packings)
    # K = 0 rests on three supports and touches about six neighbours; K = 0.5 sticks and is loose
    assert 5.0 < d["/case_000/mean_coordination_mean"] < 6.5
    assert d["/case_001/mean_coordination_mean"] < d["/case_000/mean_coordination_mean"]
    # K_wall = 0: spheres that touch a side wall rolled against it (about 50 per unit area)
    assert 30.0 < d["/case_000/wall_contact_density_mean"].mean() < 80.0


def test_the_summary_gives_no_standard_error_for_a_single_packing(tmp_path, capsys):
    config = tmp_path / "one.yaml"
    config.write_text("name: one\nreplicas: 1\nanalysis: {n_points: 21}\n")
    assert run(config, "-o", tmp_path / "one.h5") == sweep.EXIT_OK
    out = capsys.readouterr().out
    assert "from one packing (no standard error)" in out
    assert "nan" not in out


def test_existing_output_is_refused_and_overwrite_replaces_it(tmp_path, config, capsys):
    out = tmp_path / "t.h5"
    out.write_text("precious")
    assert run(config, "-o", out, "-q") == sweep.EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "t.h5 exists: use --overwrite" in err
    assert out.read_text() == "precious"
    assert run(config, "-o", out, "-q", "--overwrite") == sweep.EXIT_OK
    assert "/case_001/porosity" in read_results(out)
    # A finished run cannot be extended by --resume: it says why, not only that the file exists.
    more = tmp_path / "more.yaml"
    more.write_text(config.read_text().replace("replicas: 4", "replicas: 6"))
    capsys.readouterr()
    assert run(more, "-o", out, "-q", "--resume") == sweep.EXIT_USAGE
    assert "a finished run cannot be extended" in capsys.readouterr().err


def test_leftover_checkpoints_need_resume_or_overwrite(tmp_path, config, capsys):
    out = tmp_path / "t.h5"
    store = CheckpointStore.for_output(out)
    store.create({"config_fingerprint": "from another sweep", "packbed_version": "0",
                  "sessions": []})
    assert run(config, "-o", out, "-q") == sweep.EXIT_USAGE
    assert "holds an unfinished run: add --resume" in capsys.readouterr().err
    assert run(config, "-o", out, "-q", "--resume") == sweep.EXIT_USAGE
    assert ("checkpoints of a different config (which parameters differ is not recorded"
            in capsys.readouterr().err)
    assert run(config, "-o", out, "-q", "--overwrite") == sweep.EXIT_OK
    assert out.exists()


def _signal_self_during(monkeypatch, calls: set[int], times: int = 1):
    """Make analyse() send SIGTERM to this process (times times) on the given call numbers."""
    real = campaign.analyse
    count = [0]

    def analyse(case, packing, pairs=None):
        count[0] += 1
        if count[0] in calls:
            for _ in range(times):
                os.kill(os.getpid(), signal.SIGTERM)
        return real(case, packing, pairs)

    monkeypatch.setattr(campaign, "analyse", analyse)


def test_sigterm_stops_cleanly_and_resume_gives_the_uninterrupted_file(
        tmp_path, config, capsys, monkeypatch):
    reference = tmp_path / "ref.h5"
    assert run(config, "-o", reference, "-q") == sweep.EXIT_OK
    out = tmp_path / "t.h5"
    with monkeypatch.context() as m:
        _signal_self_during(m, {3})
        assert run(config, "-o", out) == sweep.EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "SIGTERM received: finishing the packings in hand" in err
    assert "stopped by a signal with 3 of 8 packings saved" in err
    assert "--resume" in err.splitlines()[-1]
    assert not out.exists()
    assert len(CheckpointStore.for_output(out).keys()) == 3  # the one in hand was finished
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored
    assert run(config, "-o", out, "--resume", "-q") == sweep.EXIT_OK
    assert result_differences(reference, out) == []
    sessions = read_results(out)["/case_001/timing/session"]
    assert sessions.tolist() == [1, 1, 1, 1]  # case 0 replicas 0-2 were in session 0
    assert read_results(out)["/case_000/timing/session"].tolist() == [0, 0, 0, 1]
    assert run(config, "-o", out, "--resume") == sweep.EXIT_OK
    assert "is complete: nothing to do" in capsys.readouterr().err


def test_a_second_signal_drops_the_packing_in_hand(tmp_path, config, capsys, monkeypatch):
    out = tmp_path / "t.h5"
    monkeypatch.setattr(sweep.StopSignals, "REPEAT_SECONDS", 0.0)  # any repeat is a second one
    _signal_self_during(monkeypatch, {2}, times=2)
    assert run(config, "-o", out) == sweep.EXIT_SIGINT
    err = capsys.readouterr().err
    assert "second stop signal (SIGTERM): dropped the packing in hand" in err
    assert err.count("resume with") == 1
    assert CheckpointStore.for_output(out).keys() == [(0, 0)]


def test_one_signal_delivered_twice_counts_once(tmp_path, config, capsys, monkeypatch):
    """SLURM signals a rank directly and through the launcher: the copy is not a second stop."""
    out = tmp_path / "t.h5"
    _signal_self_during(monkeypatch, {2}, times=2)
    assert run(config, "-o", out) == sweep.EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert err.count("SIGTERM received") == 1
    assert "second stop signal" not in err
    assert len(CheckpointStore.for_output(out).keys()) == 2  # the one in hand was finished


def test_a_signal_during_the_resume_scan_is_honoured(tmp_path, config, capsys, monkeypatch):
    out = tmp_path / "t.h5"
    with monkeypatch.context() as m:
        _signal_self_during(m, {3})
        assert run(config, "-o", out, "-q") == sweep.EXIT_INTERRUPTED
    real = campaign.prepare_store

    def prepare(*args, **kwargs):
        prepared = real(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGUSR1)  # rank 0 has scanned the store, tasks not begun
        return prepared

    monkeypatch.setattr(campaign, "prepare_store", prepare)
    assert run(config, "-o", out, "--resume") == sweep.EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "resuming: 3 of 8 packings found" in err
    assert "SIGUSR1 received" in err
    assert "stopped by a signal with 3 of 8 packings saved" in err
    assert len(CheckpointStore.for_output(out).keys()) == 3


def test_a_signal_during_the_final_assembly_lets_the_file_be_written(tmp_path, config, capsys,
                                                                     monkeypatch):
    """Nothing is left to compute: the sweep finishes the results file and exits 0."""
    reference = tmp_path / "ref.h5"
    assert run(config, "-o", reference, "-q") == sweep.EXIT_OK
    real = campaign.case_data

    def case_data(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*args, **kwargs)

    monkeypatch.setattr(campaign, "case_data", case_data)
    out = tmp_path / "t.h5"
    assert run(config, "-o", out) == sweep.EXIT_OK
    assert "SIGTERM received" in capsys.readouterr().err
    assert result_differences(reference, out) == []
    assert not CheckpointStore.for_output(out).directory.exists()


def test_a_stop_file_stops_the_sweep_before_it_starts_or_while_it_runs(tmp_path, config, capsys,
                                                                      monkeypatch):
    out, stop_file = tmp_path / "t.h5", tmp_path / "t.h5.stop"
    stop_file.touch()  # as jobs/sweep.sbatch does when SIGUSR1 comes before Python has started
    assert run(config, "-o", out, "--stop-file", stop_file) == sweep.EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert f"stop file {stop_file} received" in err
    # The stop file that stopped the run is removed: the resume command printed runs on.
    assert (f"stopped by its stop file {stop_file} (now removed) with 0 of 8 packings saved"
            in err)
    assert not stop_file.exists()
    real = campaign.analyse
    count = [0]

    def analyse(case, packing, pairs=None):
        count[0] += 1
        if count[0] == 2:
            stop_file.touch()
        return real(case, packing, pairs)

    monkeypatch.setattr(campaign, "analyse", analyse)
    monkeypatch.setattr(sweep.StopSignals, "FILE_CHECK_SECONDS", 0.0)
    assert run(config, "-o", out, "--resume", "-q", "--stop-file", stop_file) == (
        sweep.EXIT_INTERRUPTED)
    assert len(CheckpointStore.for_output(out).keys()) == 2
    assert not stop_file.exists()
    assert run(config, "-o", out, "--resume", "-q", "--stop-file", stop_file) == sweep.EXIT_OK


def test_a_packing_that_fails_check_is_an_error_naming_the_task(tmp_path, config, capsys,
                                                                 monkeypatch):
    monkeypatch.setattr(campaign, "check",
                        lambda packing, pairs=None: CheckReport(problems=["2 overlaps"]))
    assert run(config, "-o", tmp_path / "t.h5") == sweep.EXIT_FAILED
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last == ("packbed.sweep: error: case 0 (t: K=0.0) replica 0 (seed [2016, 0, 0]): "
                    "the packing failed check(): 2 overlaps")
    assert not (tmp_path / "t.h5").exists()


def test_print_config_and_dry_run_compute_nothing(tmp_path, config, capsys):
    assert run("--print-config") == sweep.EXIT_OK
    assert capsys.readouterr().out == DEFAULT_CONFIG_YAML
    assert run(config, "-o", tmp_path / "t.h5", "--dry-run") == sweep.EXIT_OK
    out = capsys.readouterr().out
    assert "2 case(s), 8 packings" in out
    assert "case 1 replicas 0..3  seeds [2016, 1, 0..3]" in out
    assert list(tmp_path.iterdir()) == [config]


@pytest.mark.parametrize(("text", "expected"), [
    ("adhesion: {k: 0.3}\n", "adhesion.k: unknown key"),
    ("adhesion: {K: 1.5}\n", "adhesion.K: 1.5 is not allowed: a number in [0, 1]"),
])
def test_a_bad_config_is_one_line_and_exit_2(tmp_path, capsys, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert run(path) == sweep.EXIT_USAGE
    captured = capsys.readouterr()
    assert captured.err.startswith(f"packbed.sweep: error: {path}: {expected}")
    assert captured.err.count("\n") == 1
    assert captured.out == ""
    assert run(tmp_path / "missing.yaml") == sweep.EXIT_USAGE
    assert "missing.yaml: config file not found" in capsys.readouterr().err


def test_particles_window_and_slab_options(tmp_path, capsys):
    path = tmp_path / "p.yaml"
    path.write_text("""\
replicas: 2
analysis: {kind: slab, n_points: 11, window: {y: [0.2, 0.8], z: [0.3, 0.6]}}
output: {save_particles: true}
""")
    out = tmp_path / "p.h5"
    assert run(path, "-o", out, "-q") == sweep.EXIT_OK
    d = read_results(out)
    cfg = load_config(path)
    (case,) = expand_cases(cfg)
    for replica in range(2):
        packing, _arrays, _ = campaign.build_and_analyse(cfg, case, replica)
        g = f"/case_000/particles/r{replica:06d}"
        np.testing.assert_array_equal(d[f"{g}/centers"], packing.centers)
        np.testing.assert_array_equal(d[f"{g}/supports"], packing.supports)
        # The window's profile, assembled from its bands, is the profile of the whole window.
        direct = porosity_profile(packing.centers, packing.radii, (1.0, 1.0, 1.0),
                                  case.positions(), window=Window(y0=0.2, y1=0.8, z0=0.3, z1=0.6),
                                  kind="slab", bin_width=0.1)
        np.testing.assert_allclose(d["/case_000/porosity"][replica], direct, rtol=0, atol=1e-14)
    # x: the default window's 3 diameters clear of the x walls (not used by an x profile)
    np.testing.assert_allclose(d["/case_000/window"][0], [[0.3, 0.7], [0.2, 0.8], [0.3, 0.6]],
                               rtol=0, atol=1e-15)
    assert d["/case_000/parameters/analysis/kind"] == "slab"
    assert not d["/case_000@attrs"]["loose_top_warning"]  # 0.6 is well below the bed top


def test_a_given_window_in_the_loose_top_is_flagged_and_not_called_bulk(tmp_path, capsys):
    """analysis.window.z at the top of the container (issue 10b: [0.99, 1] above a bed whose
    mean top is 0.988 printed "bulk porosity 0.9999" without a warning)."""
    path = tmp_path / "top.yaml"
    path.write_text("replicas: 2\nadhesion: {K: 0.6}\n"
                    "analysis: {n_points: 11, window: {z: [0.99, 1.0]}}\n")
    out = tmp_path / "top.h5"
    assert run(path, "-o", out) == sweep.EXIT_OK
    printed = capsys.readouterr().out
    attrs = read_results(out)["/case_000@attrs"]
    assert attrs["window_rule"] == "given"
    assert attrs["loose_top_warning"]
    assert "WARNING: it " in attrs["window_note"]
    assert "not a bulk value" in attrs["window_note"]
    assert attrs["window_note"] in printed
    assert "porosity of the window (not a bulk value)" in printed
    assert "bulk porosity" not in printed


def test_a_crash_while_writing_keeps_every_checkpoint(tmp_path, config, capsys, monkeypatch):
    reference = tmp_path / "ref.h5"
    assert run(config, "-o", reference, "-q") == sweep.EXIT_OK
    out = tmp_path / "t.h5"

    def failing_write(*args, **kwargs):
        raise OSError("disk full")

    with monkeypatch.context() as m:
        m.setattr(campaign, "write_results", failing_write)
        assert run(config, "-o", out, "-q") == sweep.EXIT_FAILED
    assert "packbed.sweep: error: disk full" in capsys.readouterr().err
    assert not out.exists()
    assert len(CheckpointStore.for_output(out).keys()) == 8
    assert run(config, "-o", out, "--resume") == sweep.EXIT_OK  # nothing left to compute
    printed = capsys.readouterr()
    assert "resuming: 8 of 8 packings found" in printed.err
    # the summary counts every packing of every run, not only this run's (none)
    assert "8 packings in all, 0 computed by this run (run 2 of 2)" in printed.out
    assert result_differences(reference, out) == []


def test_a_bed_too_shallow_for_its_adhesion_is_not_called_bulk(tmp_path, capsys):
    """Unit column 0.8 high at K = 0.8: the loose top leaves no steady range; the file and the
    summary say so."""
    path = tmp_path / "shallow.yaml"
    path.write_text("replicas: 3\nbox: {height: 0.8}\nadhesion: {K: 0.8}\n"
                    "analysis: {n_points: 21}\n")
    out = tmp_path / "shallow.h5"
    assert run(path, "-o", out) == sweep.EXIT_OK
    printed = capsys.readouterr().out
    attrs = read_results(out)["/case_000@attrs"]
    assert attrs["window_rule"] == "no steady range"
    assert "too shallow" in attrs["window_note"]
    assert "porosity of the window (not a bulk value)" in printed
    assert "bulk porosity" not in printed
    assert attrs["window_note"] in printed


def test_a_mixture_reports_its_composition_and_a_segregation_flag(tmp_path):
    path = tmp_path / "mix.yaml"
    path.write_text("replicas: 3\nsizes: {radii: [0.05, 0.025], fractions: [0.7, 0.3]}\n"
                    "analysis: {n_points: 21}\n")
    out = tmp_path / "mix.h5"
    assert run(path, "-o", out, "-q") == sweep.EXIT_OK
    d = read_results(out)
    fractions = d["/case_000/class_fraction"]
    assert fractions.shape == (3, 2)
    np.testing.assert_allclose(fractions.sum(axis=1), 1.0, rtol=1e-12)
    assert d["/case_000/composition_drift"].shape == (3, 2)
    assert d["/case_000/solid_fraction_z_by_class"].shape == (3, 2, 21)
    assert isinstance(d["/case_000@attrs"]["segregation_warning"], np.bool_)


HAMAKER = """\
replicas: 2
sizes: {radii: [0.05, 0.025], fractions: [0.7, 0.3]}
adhesion: {hamaker: {hamaker_constant: 6.5e-20, separation: 4.0e-10, density: 2500,
                     length_scale: LENGTH, wall: true}}
analysis: {n_points: 21}
"""


def test_derived_adhesion_is_the_engines_and_warns_when_capped(tmp_path, capsys):
    # 1 L = 1 mm: 50 um glass beads (r = 0.025) on each other, F/mg = 1054: capped
    (case,) = expand_cases(load_config(HAMAKER.replace("LENGTH", "1.0e-3")))
    derived = analysis.derived_adhesion(case)
    adhesion = case.packing_spec().adhesion
    for i, a in enumerate((0.05, 0.025)):
        assert derived["adhesion_K_wall"][i] == adhesion.coefficient(a, None)
        for j, b in enumerate((0.05, 0.025)):
            assert derived["adhesion_K"][i, j] == adhesion.coefficient(a, b)
    assert derived["adhesion_force_ratio"][1, 1] == pytest.approx(1054, rel=1e-3)
    assert any("caps K at 1" in line for line in sweep.adhesion_lines(case))
    # 1 L = 1 m: metre-sized spheres hardly adhere, no warning
    (big,) = expand_cases(load_config(HAMAKER.replace("LENGTH", "1.0")))
    assert not any("WARNING" in line for line in sweep.adhesion_lines(big))
    assert analysis.derived_adhesion(expand_cases(load_config(CONFIG))[0]) is None
    path = tmp_path / "h.yaml"
    path.write_text(HAMAKER.replace("LENGTH", "1.0e-3"))
    assert run(path, "-o", tmp_path / "h.h5") == sweep.EXIT_OK
    printed = capsys.readouterr().out
    assert "derived adhesion (hamaker)" in printed
    assert "caps K at 1" in printed
    d = read_results(tmp_path / "h.h5")
    np.testing.assert_array_equal(d["/case_000/adhesion_K"], derived["adhesion_K"])
    assert "case 0 (case 0)" not in printed
    assert run(path, "--dry-run") == sweep.EXIT_OK
    assert "caps K at 1" in capsys.readouterr().out


def test_a_derived_wall_coefficient_below_1_is_said_to_act_as_0(tmp_path, capsys):
    # 1 L = 0.05 m: K_wall = 0.21 and 0.84, which stick to no vertical wall (sin(theta) = 1)
    (case,) = expand_cases(load_config(HAMAKER.replace("LENGTH", "0.05")))
    assert 0.0 < analysis.derived_adhesion(case)["adhesion_K_wall"].min() < 1.0
    notes = [line for line in sweep.adhesion_lines(case) if "K_wall < 1 has no effect" in line]
    assert len(notes) == 1
    assert "r = 0.05, 0.025" in notes[0]
    assert "as with K_wall = 0" in notes[0]
    # what the note says: the packing is the one without wall adhesion, bit for bit
    spec = case.packing_spec()
    no_wall = dataclasses.replace(spec, adhesion=dataclasses.replace(spec.adhesion, wall=False))
    a = build_packing(spec, np.random.default_rng(3))
    b = build_packing(no_wall, np.random.default_rng(3))
    np.testing.assert_array_equal(a.centers, b.centers)
    path = tmp_path / "h.yaml"
    path.write_text(HAMAKER.replace("LENGTH", "0.05"))
    assert run(path, "--dry-run") == sweep.EXIT_OK
    assert "K_wall < 1 has no effect" in capsys.readouterr().out
    # K_wall = 1 (capped) and K_wall = 0 (wall: false) need no note
    (capped,) = expand_cases(load_config(HAMAKER.replace("LENGTH", "1.0e-3")))
    (off,) = expand_cases(load_config(HAMAKER.replace("LENGTH", "0.05").replace("true", "false")))
    for c in (capped, off):
        assert not any("no effect" in line for line in sweep.adhesion_lines(c))


@pytest.mark.parametrize(("gradient", "flagged"), [(0.2, True), (0.0, False)])
def test_segregation_is_flagged_when_the_window_composition_changes_with_height(gradient,
                                                                                  flagged):
    """Band figures of 30 made-up packings of a binary case whose fines' share of the solid
    grows with height (or not), with noise: measure() flags the change."""
    (case,) = expand_cases(load_config("replicas: 30\nanalysis: {n_points: 11}\n"
                                       "sizes: {radii: [0.05, 0.025], fractions: [0.7, 0.3]}\n"))
    edges = analysis.band_edges_of(case)
    rng = np.random.default_rng(7)
    n_rep, n_bands = 30, edges.size - 1
    middle = 0.5 * (edges[:-1] + edges[1:])
    fines = 0.3 + gradient * (middle - 0.5) + 0.01 * rng.standard_normal((n_rep, n_bands))
    solid = 0.58 * 0.16 * np.diff(edges)  # the core is 0.4 x 0.4
    bands = {
        "porosity_bands": 0.42 + 0.01 * rng.standard_normal((n_rep, n_bands, 11)),
        "solid_volume_bands": solid[None, :, None] * np.stack([1.0 - fines, fines], axis=2),
        "coordination_bands": np.ones((n_rep, n_bands, 2)),
        "wall_contacts_bands": np.ones((n_rep, n_bands, 4)),
    }
    measured = analysis.measure(case, bands, np.full(n_rep, 1.0))
    assert measured.attrs["segregation_warning"] == flagged
    change = measured.per_packing["composition_drift"][:, 1]
    height = np.diff(measured.per_packing["window"][0, 2])[0]
    assert np.mean(change) == pytest.approx(gradient * height, abs=0.01)


def test_a_wide_bed_is_piloted_on_a_smaller_floor_of_the_same_height(monkeypatch):
    """The first spheres of a wide floor only land on it: --dry-run times a thin layer of fines
    on a floor cut down to about PILOT_MAX_SPHERES spheres, at the bed's own height."""
    cfg = load_config("box: {lx: 1, ly: 1, height: 0.016}\nsizes: {radii: [0.001]}\n"
                      "replicas: 2\n")
    (case,) = expand_cases(cfg)
    timed = []

    def build_and_analyse(cfg, case, replica, poll=None):
        timed.append(case)
        raise KeyboardInterrupt  # nothing to build: only which case would be timed

    monkeypatch.setattr(campaign, "build_and_analyse", build_and_analyse)
    with pytest.raises(KeyboardInterrupt):
        campaign.pilot(cfg, case)
    box = timed[0].params.box
    assert box.height == 0.016
    assert 0.05 < box.lx == box.ly < 0.2  # sqrt(30,000 / 2.2 million) of the floor's side
    assert analysis.estimate_spheres(timed[0]) < 1.2 * campaign.PILOT_MAX_SPHERES
    assert timed[0].params.analysis.n_points == round(1000 * box.lx) + 1


def test_ctrl_c_inside_a_kernel_is_an_interrupt_not_a_failed_packing(monkeypatch, config):
    """numba can turn a KeyboardInterrupt raised inside a compiled call into a SystemError
    caused by it (seen with numba 0.59 under mpiexec): the sweep must still stop as on Ctrl-C."""
    def check(packing):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("returned a result with an exception set") from exc

    monkeypatch.setattr(campaign, "check", check)
    cfg = load_config(config)
    with pytest.raises(KeyboardInterrupt):
        campaign.build_and_analyse(cfg, expand_cases(cfg)[0], 0)


def test_a_small_significant_change_is_printed_with_the_digits_of_its_error():
    assert sweep._signed_pm(-1.234e-5, 2.1e-6) == "-0.0000123 +/- 0.0000021"
    assert sweep._signed_pm(0.0123, 0.004) == "+0.0123 +/- 0.0040"
    assert sweep._signed_pm(0.5, 0.02) == "+0.500 +/- 0.020"


def test_a_rounds_forced_progress_line_is_not_repeated(capsys):
    progress = sweep.Progress(enabled=True, interval=10.0)
    progress.round(1, 0, 10)
    progress(1, 100, 10)
    progress(1, 100, 10, force=True)  # the round's end, with nothing new to say
    assert capsys.readouterr().err.count("[1/1] 100.0%") == 1


def test_an_auto_sweeps_progress_counts_across_its_batches(capsys):
    progress = sweep.Progress(enabled=True, interval=0.0, auto_max=40)
    progress.round(8, 0, 80)
    progress(8, 800, 80, force=True)
    progress.end_round(800)
    progress.round(11, 8, 30)
    progress(3, 300, 30, force=True)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("[8/8 planned so far, up to 40]")
    assert lines[1].startswith("[11/11 planned so far, up to 40]")
    assert "100.0%" not in "".join(lines)
    assert all(line.endswith("(this batch)") for line in lines)


def test_the_dry_run_warns_of_a_bed_too_shallow_for_a_bulk_value():
    shallow, = expand_cases(load_config("sizes: {radii: [0.01]}\nstopping: {max_spheres: 2000}\n"))
    message = analysis.shallow_bed(shallow)
    assert message.startswith("its bed is expected to be about 0.0")
    assert "too shallow for a steady range" in message
    deep, = expand_cases(load_config(""))
    assert analysis.shallow_bed(deep) is None
    given, = expand_cases(load_config("sizes: {radii: [0.01]}\nstopping: {max_spheres: 2000}\n"
                                      "analysis: {window: {z: [0.0, 0.02]}}\n"))
    assert analysis.shallow_bed(given) is None
