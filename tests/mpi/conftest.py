"""MPI tests: run as `mpiexec -n 2 python -m pytest tests/mpi -p no:cacheprovider`; they pass on
one rank too. Every rank runs every test in the same order, so collectives match."""

import faulthandler
import shutil
import tempfile

import pytest

from packbed import campaign, parallel
from packbed.config import expand_cases, load_config

# A test still running after this many seconds is deadlocked: dump the stacks and exit, so a
# hang ends the job (mpiexec then stops the other ranks) instead of blocking CI for hours. The
# kernels are compiled before any test's clock starts (_compiled_kernels): a cold compile on a
# slow, loaded machine took longer than a test and once tripped a 90 s watchdog in CI.
WATCHDOG_SECONDS = 300

# The smallest sweep that loads every kernel the tests below run (both adhesion modes).
WARM_UP_CONFIG = """\
name: warm-up
replicas: 1
adhesion: {K: [0.0, 0.4]}
"""


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernels():
    """Load (on a machine's first run: compile) the kernels once, outside every watchdog."""
    campaign.load_kernels(expand_cases(load_config(WARM_UP_CONFIG)))


@pytest.fixture(autouse=True)
def _watchdog(_compiled_kernels):
    faulthandler.dump_traceback_later(WATCHDOG_SECONDS, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="session")
def ctx():
    return parallel.start()


@pytest.fixture
def shared_dir(ctx):
    """A fresh directory that every rank sees (made by rank 0, removed after the test)."""
    path = ctx.bcast(tempfile.mkdtemp(prefix="packbed-mpi-") if ctx.is_root else None)
    yield path
    ctx.all_true(True)  # every rank is done with it
    if ctx.is_root:
        shutil.rmtree(path)
