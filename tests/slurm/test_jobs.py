"""jobs/sweep.sbatch and jobs/paper.sbatch under a real one-node SLURM: the results file equals
plain mpiexec's, through the time limit with requeues, scancel and resubmission, an early
SIGUSR1, a job array, and the srun launcher."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, job_env, job_info, run_plain, sbatch, wait_for

from packbed.io import CheckpointStore, read_results, result_differences

pytestmark = pytest.mark.slurm

SWEEP = ROOT / "jobs" / "sweep.sbatch"
PAPER = ROOT / "jobs" / "paper.sbatch"

SMALL = ("name: small\nreplicas: 6\nsizes: {radii: [0.05]}\nadhesion: {K: [0.0, 0.5]}\n"
         "analysis: {n_points: 21}\n")
# About 200 packings of 7,500 spheres: some 20 s on the 2 cores.
MEDIUM = ("name: medium\nreplicas: 100\nsizes: {radii: [0.025]}\nadhesion: {K: [0.0, 0.3]}\n"
          "analysis: {n_points: 51}\n")
# slurmctld sends the --signal warning at its first check (every 30 s) with end - now <= the
# warning time + 30 s: with --time=1 --signal=B:USR1@30 that is the first check after the start,
# 0 to 30 s in, and after a requeue, whose start falls just after a check, within 2 s, every
# time (measured: 10 runs, nothing computed). @10 gives every run 20 to 50 s before USR1 and at
# least 10 s before the time limit. The test sizes its sweep to LONG_SECONDS on this machine
# (from the time MEDIUM's reference takes, start-up included, so the work is some 75 s: more
# than one run gets, however fast the machine is).
TIME_LIMIT = ["--time=1", "--signal=B:USR1@10"]
LONG_SECONDS = 90.0


@pytest.fixture(scope="module")
def work(tmp_path_factory, cluster):
    """A directory with the configs and their plain-mpiexec results (the references)."""
    directory = tmp_path_factory.mktemp("slurm")
    for name, text in (("small", SMALL), ("medium", MEDIUM)):
        (directory / f"{name}.yaml").write_text(text)
    return directory


class References:
    """reference(name): the results file of plain `mpiexec -n 2`, computed once per config;
    reference.seconds[name]: how long that took."""

    def __init__(self, work):
        self.work, self.done, self.seconds = work, {}, {}

    def __call__(self, name: str):
        if name not in self.done:
            self.done[name] = self.work / f"{name}-ref.h5"
            started = time.monotonic()
            run_plain(self.work / f"{name}.yaml", self.done[name])
            self.seconds[name] = time.monotonic() - started
        return self.done[name]


@pytest.fixture(scope="module")
def reference(work):
    return References(work)


def _log(work, job: str) -> str:
    return (work / f"job-{job}.log").read_text()


def _sessions(out) -> np.ndarray:
    data = read_results(out)
    return np.concatenate([data[f"/case_{c:03d}/timing/session"]
                           for c in range(data["/@attrs"]["n_cases"])])


def test_sbatch_gives_the_file_of_plain_mpiexec(work, reference):
    out = work / "small.h5"
    job = sbatch(SWEEP, work / "small.yaml", out, cwd=work)
    info = wait_for(job)
    assert (info["JobState"], info["ExitCode"]) == ("COMPLETED", "0:0"), _log(work, job)
    assert result_differences(reference("small"), out) == []
    assert read_results(out)["/run@attrs"]["slurm_job_id"] == job


def test_the_time_limit_stops_requeues_and_resumes_to_the_same_file(work, reference):
    """TIME_LIMIT on LONG_SECONDS of work: the job stops cleanly (75), requeues itself and
    resumes until done; every packing is computed exactly once."""
    reference("medium")
    replicas = math.ceil(100 * LONG_SECONDS / reference.seconds["medium"])
    (work / "long.yaml").write_text(MEDIUM.replace("medium", "long").replace(
        "replicas: 100", f"replicas: {replicas}"))
    total = 2 * replicas
    out = work / "long.h5"
    job = sbatch(SWEEP, work / "long.yaml", out, cwd=work,
                 options=TIME_LIMIT)
    info = wait_for(job, timeout=540)
    log = _log(work, job)
    assert (info["JobState"], info["ExitCode"]) == ("COMPLETED", "0:0"), log
    runs = int(info["Restarts"]) + 1
    assert runs >= 2, log
    assert log.count("sweep exited with status 75") == runs - 1, log
    assert log.count("requeueing job") == runs - 1, log
    assert "second stop signal" not in log
    assert "MPI_Abort" not in log
    # Saved at each stop, found at each resume: nothing lost, nothing computed again.
    saved = [int(n) for n in re.findall(
        rf"stopped by (?:a signal|its stop file \S+ \(now removed\)) with (\d+) of {total}",
        log)]
    found = [int(n) for n in re.findall(rf"resuming: (\d+) of {total} packings found", log)]
    assert len(saved) == len(found) == runs - 1, log
    assert found == saved, log
    new = np.diff([0, *saved, total])
    assert np.bincount(_sessions(out), minlength=runs).tolist() == new.tolist()
    assert result_differences(reference("long"), out) == []


def test_sigusr1_before_the_sweep_has_started_is_honoured(work, reference):
    """The batch script's stop file carries a signal that comes before Python or MPI is up."""
    out = work / "early.h5"
    job = sbatch(SWEEP, work / "medium.yaml", out, cwd=work)
    wait_for(job, states={"RUNNING"})
    log = work / f"job-{job}.log"
    deadline = time.monotonic() + 60
    while not (log.exists() and f"job {job} (restart 0)" in log.read_text()):
        assert time.monotonic() < deadline, "the batch script did not start"
        time.sleep(0.01)  # then the script has set its traps and is launching the sweep
    subprocess.run(["scancel", "--batch", "--signal=USR1", job], check=True)
    info = wait_for(job, timeout=240)
    text = _log(work, job)
    assert (info["JobState"], info["ExitCode"], info["Restarts"]) == ("COMPLETED", "0:0", "1")
    assert re.search(r"stopped by its stop file \S+ \(now removed\) with 0 of 200 packings "
                     "saved", text), text
    assert "resuming: 0 of 200 packings found" in text
    assert result_differences(reference("medium"), out) == []


def test_scancel_then_resubmission_loses_nothing(work, reference):
    out = work / "cancelled.h5"
    store = CheckpointStore.for_output(out)
    job = sbatch(SWEEP, work / "medium.yaml", out, cwd=work)
    wait_for(job, states={"RUNNING"})
    while not (store.exists() and len(store.keys()) >= 20):
        assert job_info(job)["JobState"] == "RUNNING", _log(work, job)
        time.sleep(0.1)
    subprocess.run(["scancel", job], check=True)
    info = wait_for(job)
    assert info["JobState"] == "CANCELLED"
    assert info["Restarts"] == "0"  # a cancelled job is not requeued
    assert not out.exists()
    kept = len(store.keys())
    assert 20 <= kept < 200
    again = sbatch(SWEEP, work / "medium.yaml", out, cwd=work)
    info = wait_for(again)
    assert (info["JobState"], info["ExitCode"]) == ("COMPLETED", "0:0"), _log(work, again)
    assert f"resuming: {kept} of 200 packings found" in _log(work, again)
    assert result_differences(reference("medium"), out) == []
    assert np.bincount(_sessions(out)).tolist() == [kept, 200 - kept]


TINY = {"fig2": "replicas: 2\nsizes: {radii: [0.05]}\n",
        "fig3": "replicas: 1\nsizes: {radii: [0.05]}\nadhesion: {K: [0.0, 1.0]}\n",
        "fig4": "replicas: 1\nsizes: {radii: [0.05, 0.025], fractions: [0.76, 0.24]}\n",
        "four-fraction": "replicas: 1\nsizes: {radii: [0.05, 0.04, 0.03, 0.025], "
                         "fractions: [0.25, 0.25, 0.25, 0.25]}\nadhesion: {K: 0.3}\n"}


def test_paper_sbatch_as_a_job_array_gives_each_case_its_file(tmp_path, cluster):
    """jobs/paper.sbatch's array over the four cases, with tiny configs under the same names."""
    (tmp_path / "jobs").mkdir()
    (tmp_path / "results").mkdir()
    shutil.copy(SWEEP, tmp_path / "jobs")
    shutil.copy(PAPER, tmp_path / "jobs")
    for name, text in TINY.items():
        (tmp_path / "jobs" / f"{name}.yaml").write_text(f"name: {name}\n{text}")
    job = sbatch(tmp_path / "jobs" / "paper.sbatch", cwd=tmp_path,
                 options=["--ntasks=1", "--ntasks-per-node=1"])
    for task, name in enumerate(TINY):
        info = wait_for(f"{job}_{task}")
        assert (info["JobState"], info["ExitCode"]) == ("COMPLETED", "0:0"), name
        reference = tmp_path / f"{name}-ref.h5"
        done = subprocess.run([sys.executable, "-m", "packbed.sweep",
                               str(tmp_path / "jobs" / f"{name}.yaml"), "-o", str(reference),
                               "-q"], env=job_env(), capture_output=True, text=True,
                              check=False)
        assert done.returncode == 0, done.stderr
        result = tmp_path / "results" / f"{name}.h5"
        assert result_differences(reference, result) == []
        assert read_results(result)["/run@attrs"]["slurm_job_id"] == f"{job}_{task}"


def test_the_srun_launcher_gives_the_file_of_plain_mpiexec(work, reference):
    """PACKBED_LAUNCHER=srun with PMI2: the mpich wheel's MPICH speaks it, as site MPIs do."""
    out = work / "srun.h5"
    job = sbatch(SWEEP, work / "small.yaml", out, cwd=work,
                 env=job_env(PACKBED_LAUNCHER="srun", PACKBED_SRUN_MPI="pmi2"))
    info = wait_for(job)
    assert (info["JobState"], info["ExitCode"]) == ("COMPLETED", "0:0"), _log(work, job)
    data = read_results(out)
    assert data["/run@attrs"]["n_ranks"] == 2
    assert result_differences(reference("small"), out) == []
