"""The job scripts under a real one-node SLURM (scripts/slurm_cluster.sh), no mocks.

Run as `python -m pytest -q -p no:cacheprovider -m slurm tests/slurm` (as root: the script
installs slurm-wlm and munge with apt-get if they are missing and starts the daemons). Where root
or apt-get is missing the tests are skipped with the reason; under CI=true they fail instead.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from packbed import parallel

ROOT = Path(__file__).resolve().parents[2]
CLUSTER = ROOT / "scripts" / "slurm_cluster.sh"
# Every job on the 2-CPU node: the scripts' 32 ranks per node and 4G per CPU do not fit.
FIT = ["--ntasks=2", "--ntasks-per-node=2", "--mem-per-cpu=1G"]
FINAL = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY",
         "BOOT_FAIL", "DEADLINE", "PREEMPTED"}


@pytest.fixture(scope="session")
def cluster():
    """A running one-node SLURM; skipped (failed under CI) where root or apt-get is missing."""
    missing = None
    if os.geteuid() != 0:
        missing = "needs root to start munged, slurmctld and slurmd"
    elif shutil.which("slurmctld") is None and shutil.which("apt-get") is None:
        missing = "slurm-wlm is not installed and there is no apt-get to install it"
    if missing is not None:
        if os.environ.get("CI"):
            pytest.fail(f"SLURM tests cannot run under CI: {missing}")
        pytest.skip(f"SLURM tests skipped: {missing}")
    was_up = subprocess.run(["bash", str(CLUSTER), "status"], capture_output=True,
                            check=False).returncode == 0
    done = subprocess.run(["bash", str(CLUSTER), "start"], capture_output=True, text=True,
                          check=False, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    yield CLUSTER
    if not was_up:  # leave the machine as found
        subprocess.run(["bash", str(CLUSTER), "stop"], capture_output=True, check=False)


def job_env(**extra: str) -> dict[str, str]:
    """The submitting environment: this checkout first on the path, no MPI launcher leftovers."""
    env = {k: v for k, v in os.environ.items()
           if k not in parallel.LAUNCHER_VARIABLES and not k.startswith("SLURM_")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.update(extra)
    return env


def sbatch(script: Path, *args, cwd: Path, options=(), env=None) -> str:
    """Submit script (from cwd) with FIT and options; return the job id."""
    done = subprocess.run(
        ["sbatch", "--parsable", *FIT, f"--output={cwd}/job-%j.log", *options, str(script),
         *map(str, args)],
        cwd=cwd, env=env or job_env(), capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().split(";")[0]


def job_info(job: str) -> dict[str, str]:
    """scontrol's fields of a job (JobState, Restarts, ExitCode, ...)."""
    text = subprocess.run(["scontrol", "show", "job", "-o", job], capture_output=True,
                          text=True, check=True).stdout
    return dict(re.findall(r"(\w+)=(\S*)", text))


def wait_for(job: str, states=FINAL, timeout=300.0) -> dict[str, str]:
    """Poll until the job is in one of states; return its fields."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = job_info(job)
        if info["JobState"] in states:
            return info
        time.sleep(0.5)
    subprocess.run(["scancel", job], check=False)
    raise AssertionError(f"job {job} not in {sorted(states)} after {timeout} s: {info}")


def run_plain(config: Path, out: Path, ranks: int = 2) -> None:
    """The reference: the same sweep with plain mpiexec, outside SLURM."""
    done = subprocess.run(
        ["mpiexec", "-n", str(ranks), sys.executable, "-m", "packbed.sweep", str(config), "-o",
         str(out), "-q"], env=job_env(NUMBA_NUM_THREADS="1"), capture_output=True, text=True,
        check=False, timeout=600)
    assert done.returncode == 0, done.stderr
