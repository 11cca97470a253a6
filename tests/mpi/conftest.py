"""MPI tests: run as `mpiexec -n 2 python -m pytest tests/mpi -p no:cacheprovider`; they pass on
one rank too. Every rank runs every test in the same order, so collectives match."""

import faulthandler
import shutil
import tempfile

import pytest

from packbed import parallel

# A test still running after this many seconds is deadlocked: dump the stacks and exit, so a
# hang ends the job (mpiexec then stops the other ranks) instead of blocking CI for hours.
WATCHDOG_SECONDS = 90


@pytest.fixture(autouse=True)
def _watchdog():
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
