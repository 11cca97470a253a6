"""`mpiexec -n N python -m packbed.sweep` as a user runs it: identical on 1, 2, 3 ranks, killed and
resumed, stopped by SIGTERM, a failing rank, bad configs."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from packbed import campaign, parallel, sweep
from packbed.config import expand_cases, load_config
from packbed.io import CheckpointStore, read_results, result_differences

MPIEXEC = shutil.which("mpiexec")
pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="needs mpiexec (the mpich wheel)")

# About 7,500 spheres per packing (some 0.05 s each): long enough to interrupt mid-way.
CONFIG = """\
name: cli
replicas: 20
sizes: {radii: [0.025]}
adhesion: {K: [0.0, 0.3]}
analysis: {n_points: 51}
"""


def _env():
    env = {k: v for k, v in os.environ.items() if k not in parallel.LAUNCHER_VARIABLES}
    env["NUMBA_NUM_THREADS"] = "1"
    return env


def _command(ranks, *args):
    return [MPIEXEC, "-n", str(ranks), sys.executable, "-m", "packbed.sweep",
            *[str(a) for a in args]]


def _run(ranks, *args, timeout=120):
    return subprocess.run(_command(ranks, *args), capture_output=True, text=True, env=_env(),
                          timeout=timeout, check=False)


def _wait_for_checkpoints(out, count, proc, timeout=60.0):
    store = CheckpointStore.for_output(out)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if store.directory.is_dir() and len(store.keys()) >= count:
            return
        assert proc.poll() is None, "the run ended before it could be interrupted"
        time.sleep(0.005)
    raise AssertionError("no checkpoints appeared")


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("cli")
    (directory / "cli.yaml").write_text(CONFIG)
    cfg = load_config(CONFIG)
    campaign.build_and_analyse(cfg, expand_cases(cfg)[0], 0)  # compile the kernels into the cache
    return directory


@pytest.fixture(scope="module")
def reference(workdir):
    result = _run(1, workdir / "cli.yaml", "-o", workdir / "ref.h5", "-q")
    assert result.returncode == 0, result.stderr
    assert result.stdout == result.stderr == ""
    return workdir / "ref.h5"


@pytest.mark.parametrize("ranks", [2, 3])
def test_same_datasets_on_1_2_and_3_ranks(workdir, reference, ranks):
    out = workdir / f"n{ranks}.h5"
    result = _run(ranks, workdir / "cli.yaml", "-o", out)
    assert result.returncode == 0, result.stderr
    assert result_differences(reference, out) == []
    data = read_results(out)
    assert data["/run@attrs"]["n_ranks"] == ranks
    ranks_used = set(np.concatenate([data["/case_000/timing/rank"],
                                     data["/case_001/timing/rank"]]).tolist())
    assert ranks_used == set(range(ranks))
    assert "[40/40] 100.0%" in result.stderr
    assert "spheres/s" in result.stderr


def test_32_ranks_on_2_cores_give_the_file_of_1_rank(workdir, reference):
    """Many ranks, oversubscribed: correctness of the hand-out and the gather, not speed."""
    out = workdir / "n32.h5"
    result = _run(32, workdir / "cli.yaml", "-o", out, "-q", timeout=300)
    assert result.returncode == 0, result.stderr
    assert result_differences(reference, out) == []
    data = read_results(out)
    assert data["/run@attrs"]["n_ranks"] == 32
    assert data["/run/rank_packings"].sum() == 40


def test_a_killed_run_resumes_to_the_same_file(workdir, reference):
    out = workdir / "killed.h5"
    proc = subprocess.Popen(_command(2, workdir / "cli.yaml", "-o", out, "-q"), env=_env(),
                            start_new_session=True, stderr=subprocess.DEVNULL)
    _wait_for_checkpoints(out, 4, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # like a node failure: no chance to clean up
    proc.wait(timeout=30)
    saved = len(CheckpointStore.for_output(out).keys())
    assert not out.exists()
    assert 4 <= saved < 40
    result = _run(2, workdir / "cli.yaml", "-o", out, "--resume")
    assert result.returncode == 0, result.stderr
    assert f"resuming: {saved} of 40 packings found" in result.stderr
    assert result_differences(reference, out) == []
    data = read_results(out)
    sessions = np.concatenate([data["/case_000/timing/session"],
                               data["/case_001/timing/session"]])
    assert (sessions == 1).sum() == 40 - saved  # only the missing packings were computed


def test_sigterm_stops_every_rank_and_says_how_to_resume(workdir, reference):
    out = workdir / "term.h5"
    proc = subprocess.Popen(_command(2, workdir / "cli.yaml", "-o", out), env=_env(),
                            stderr=subprocess.PIPE, text=True)
    _wait_for_checkpoints(out, 4, proc)
    proc.send_signal(signal.SIGTERM)  # mpiexec passes it on to every rank
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == sweep.EXIT_INTERRUPTED, err
    assert "SIGTERM received" in err
    assert "resume with:" in err
    resume = err.strip().splitlines()[-1].split()
    assert resume[:3] == ["mpiexec", "-n", "2"]
    assert resume[-1] == "--resume"
    assert not out.exists()
    result = _run(2, *resume[6:])  # the printed command's arguments
    assert result.returncode == 0, result.stderr
    assert result_differences(reference, out) == []


def test_ctrl_c_gives_one_message_from_rank_0_and_status_130(workdir):
    out = workdir / "sigint.h5"
    proc = subprocess.Popen(_command(2, workdir / "cli.yaml", "-o", out, "-q"), env=_env(),
                            stderr=subprocess.PIPE, text=True)
    _wait_for_checkpoints(out, 2, proc)
    proc.send_signal(signal.SIGINT)  # Ctrl-C: mpiexec passes SIGINT on to every rank
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == sweep.EXIT_SIGINT, err
    assert "MPI_Abort" not in err
    assert err.count("resume with") == 1
    assert err.startswith("packbed.sweep: interrupted (SIGINT); finished packings are kept")
    assert len(CheckpointStore.for_output(out).keys()) >= 2


def test_one_sigterm_delivered_twice_to_every_rank_counts_once(workdir, reference):
    """As under SLURM at the time limit: to each rank directly and through the launcher."""
    out = workdir / "term2.h5"
    proc = subprocess.Popen(_command(2, workdir / "cli.yaml", "-o", out), env=_env(),
                            stderr=subprocess.PIPE, text=True)
    _wait_for_checkpoints(out, 2, proc)
    found = subprocess.run(["pgrep", "-f", "packbed.sweep.*term2.h5"], capture_output=True,
                           text=True, check=False).stdout.split()
    ranks = sorted({int(pid) for pid in found} - {proc.pid})  # the ranks, not mpiexec
    assert len(ranks) == 2
    for pid in ranks:
        os.kill(pid, signal.SIGTERM)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == sweep.EXIT_INTERRUPTED, err
    assert "second stop signal" not in err
    assert "MPI_Abort" not in err
    result = _run(2, workdir / "cli.yaml", "-o", out, "--resume")
    assert result.returncode == 0, result.stderr
    assert result_differences(reference, out) == []


FAIL_ON_RANK_1 = """
import os, sys
from packbed import campaign, sweep
real = campaign.analyse
def analyse(case, packing, pairs=None):
    if os.environ["PMI_RANK"] == "1":
        raise RuntimeError("injected failure")
    return real(case, packing, pairs)
campaign.analyse = analyse
sys.exit(sweep.main(sys.argv[1:]))
"""


def test_a_rank_that_raises_ends_the_job_in_seconds(workdir):
    config = workdir / "long.yaml"
    config.write_text(CONFIG.replace("replicas: 20", "replicas: 400"))  # ~40 s for rank 0 alone
    started = time.monotonic()
    result = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-c", FAIL_ON_RANK_1, str(config), "-o",
         str(workdir / "long.h5"), "-q"],
        capture_output=True, text=True, env=_env(), timeout=120, check=False)
    elapsed = time.monotonic() - started
    assert result.returncode != 0
    assert elapsed < 15.0
    assert re.search(r"^rank 1: packbed\.sweep: error: case 0 \(cli: K=0\.0\) replica (\d+) "
                     r"\(seed \[2016, 0, \1\]\): RuntimeError: injected failure$",
                     result.stderr, re.MULTILINE), result.stderr
    assert not (workdir / "long.h5").exists()


@pytest.mark.parametrize(("text", "expected"), [
    ("replicas: 4\nadhesion: {K_wal: 0.1}\n", ("adhesion.K_wal: unknown key (did you mean "
                                              "K_wall?); allowed keys: K, K_wall, classes, "
                                              "hamaker")),
    ("replicas: four\n", ("replicas: 'four' is not allowed: an integer >= 1, or {auto: "
                          "{target_se: SE, quantity: bulk|profile|both, min: 8, max: 2000, "
                          "batch: 8}}")),
    ("adhesion: {K: 1.5}\n", "adhesion.K: 1.5 is not allowed: a number in [0, 1]"),
    ("adhesion: {K: []}\n", ("adhesion.K: [] is not allowed: a list of at least one value "
                              "(each value gives a case)")),
    (None, "config file not found"),
])
def test_a_bad_config_gives_one_line_and_a_non_zero_exit_on_every_rank(workdir, text,
                                                                      expected):
    path = workdir / "missing.yaml"
    if text is not None:
        path = workdir / "bad.yaml"
        path.write_text(text)
    result = _run(2, path)
    assert result.returncode == sweep.EXIT_USAGE
    assert result.stdout == ""
    assert result.stderr == f"packbed.sweep: error: {path}: {expected}\n"


AUTO = """\
name: auto
replicas: {auto: {target_se: 0.0005, min: 4, batch: 4, max: 16}}
sizes: {radii: [0.025]}
adhesion: {K: [0.0, 0.3]}
analysis: {n_points: 51}
"""


def test_replicas_auto_gives_one_file_on_1_2_and_3_ranks_and_after_a_kill(workdir):
    (workdir / "auto.yaml").write_text(AUTO)
    outs = []
    for ranks in (1, 2, 3):
        outs.append(workdir / f"auto{ranks}.h5")
        result = _run(ranks, workdir / "auto.yaml", "-o", outs[-1])
        assert result.returncode == 0, result.stderr
        assert result_differences(outs[0], outs[-1]) == []
    data = read_results(outs[0])
    counts = [int(data[f"/case_{i:03d}@attrs"]["replicas"]) for i in (0, 1)]
    assert counts != [4, 4]  # some case needed more than its first batch
    # Killed on 2 ranks after the first checkpoints, resumed on 1: the same file.
    killed = workdir / "auto-killed.h5"
    proc = subprocess.Popen(_command(2, workdir / "auto.yaml", "-o", killed, "-q"), env=_env(),
                            start_new_session=True, stderr=subprocess.DEVNULL)
    _wait_for_checkpoints(killed, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    result = _run(1, workdir / "auto.yaml", "-o", killed, "--resume")
    assert result.returncode == 0, result.stderr
    assert result_differences(outs[0], killed) == []
