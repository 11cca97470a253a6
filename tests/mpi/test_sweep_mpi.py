"""The sweep over all ranks gives what building each packing alone gives, number for number."""

from pathlib import Path

import numpy as np

from packbed import analysis, campaign, replicas, sweep
from packbed.config import expand_cases, load_config
from packbed.io import read_results, result_differences

CONFIG = """\
name: mpi
replicas: 5
adhesion: {K: [0.0, 0.4]}
analysis: {n_points: 41}
"""


def test_sweep_equals_packings_built_one_by_one(ctx, shared_dir):
    config = Path(shared_dir) / "mpi.yaml"
    out = Path(shared_dir) / "mpi.h5"
    if ctx.is_root:
        config.write_text(CONFIG)
    ctx.all_true(True)
    assert sweep.main([str(config), "-o", str(out), "-q"]) == sweep.EXIT_OK
    if not ctx.is_root:
        return
    data = read_results(out)
    assert data["/run@attrs"]["n_ranks"] == ctx.size
    cfg = load_config(CONFIG)
    ranks = set()
    for case in expand_cases(cfg):
        g = f"/case_{case.index:03d}"
        ranks.update(data[f"{g}/timing/rank"].tolist())
        rows = [campaign.build_and_analyse(cfg, case, replica)[1]
                for replica in range(case.replicas)]
        for replica, arrays in enumerate(rows):
            assert data[f"{g}/porosity_z"][replica].tobytes() == arrays["porosity_z"].tobytes()
            assert data[f"{g}/n_spheres"][replica] == arrays["n_spheres"]
            assert data[f"{g}/seed_entropy"][replica].tolist() == [2016, case.index, replica]
        # The window and its figures follow from the packings alone.
        measured = analysis.measure(case, {n: np.stack([a[n] for a in rows])
                                        for n in analysis.BAND_ARRAYS},
                                 np.array([a["bed_top"] for a in rows]))
        for name in ("porosity", "bulk_porosity", "window", "wall_contact_density"):
            assert data[f"{g}/{name}"].tobytes() == measured.per_packing[name].tobytes(), name
        assert data[f"{g}@attrs"]["window_rule"] == measured.attrs["window_rule"]
        np.testing.assert_allclose(data[f"{g}/porosity_mean"],
                                   data[f"{g}/porosity"].mean(axis=0), rtol=1e-12)
    assert ranks == set(range(ctx.size))  # every rank computed some packings


AUTO = """\
name: mpi-auto
replicas: {auto: {target_se: 0.004, min: 4, batch: 3, max: 13}}
adhesion: {K: [0.0, 0.5]}
analysis: {n_points: 41}
"""


def _expected_count(cfg, case):
    """The replicas: auto count found by building packings 0, 1, ... one by one here."""
    rows = []
    for n in case.auto.counts():
        rows += [campaign.build_and_analyse(cfg, case, r)[1] for r in range(len(rows), n)]
        figure = replicas.target_figure(case, {k: np.stack([a[k] for a in rows])
                                               for k in replicas.target_arrays(case)})
        if figure <= case.auto.target_se:
            return n, rows
    return case.auto.max, rows


def test_auto_replicas_stop_where_one_by_one_builds_do_and_resume_identically(
        ctx, shared_dir, monkeypatch):
    config = Path(shared_dir) / "auto.yaml"
    reference, out = Path(shared_dir) / "ref.h5", Path(shared_dir) / "auto.h5"
    stop_file = Path(shared_dir) / "stop"
    if ctx.is_root:
        config.write_text(AUTO)
    ctx.all_true(True)
    assert sweep.main([str(config), "-o", str(reference), "-q"]) == sweep.EXIT_OK
    # Stopped in the first batch (rank 0 makes the stop file at its 3rd packing), resumed.
    monkeypatch.setattr(sweep.StopSignals, "FILE_CHECK_SECONDS", 0.0)
    real, calls = campaign.analyse, [0]

    def analyse(case, packing, pairs=None):
        calls[0] += 1
        if ctx.is_root and calls[0] == 3:
            stop_file.touch()
        return real(case, packing, pairs)

    monkeypatch.setattr(campaign, "analyse", analyse)
    argv = [str(config), "-o", str(out), "-q", "--stop-file", str(stop_file)]
    assert sweep.main(argv) == sweep.EXIT_INTERRUPTED
    if ctx.is_root:
        assert not stop_file.exists()  # removed by the run it stopped
    ctx.all_true(True)
    assert sweep.main([*argv, "--resume"]) == sweep.EXIT_OK
    if not ctx.is_root:
        return
    assert result_differences(reference, out) == []
    data = read_results(reference)
    assert data["/run@attrs"]["n_ranks"] == ctx.size
    cfg = load_config(AUTO)
    for case in expand_cases(cfg):
        g = f"/case_{case.index:03d}"
        n, rows = _expected_count(cfg, case)
        assert int(data[f"{g}@attrs"]["replicas"]) == n
        for replica in range(n):
            assert (data[f"{g}/porosity_z"][replica].tobytes()
                    == rows[replica]["porosity_z"].tobytes())


def test_dry_run_times_pilots_on_every_rank_and_prints_once(ctx, shared_dir, capsys):
    config = Path(shared_dir) / "dry.yaml"
    if ctx.is_root:
        config.write_text(AUTO)
    ctx.all_true(True)
    assert sweep.main([str(config), "--dry-run"]) == sweep.EXIT_OK
    out = capsys.readouterr().out
    if not ctx.is_root:
        assert out == ""
        return
    at_once = f" on {ctx.size} ranks at once" if ctx.size > 1 else ""
    assert f"pilot packing(s) timed now{at_once}: about" in out
    assert f"on {ctx.size} rank(s) about" in out
    assert sorted(p.name for p in Path(shared_dir).iterdir()) == ["dry.yaml"]
