"""MPI for the sweep, with a serial fallback: the only module that imports mpi4py.

mpi4py is imported inside start(), so importing packbed has no side effects. Work is shared by a
task counter in an MPI window on rank 0 that every rank, rank 0 included, advances with an
atomic fetch-and-add (passive target, one lock_all epoch for the whole run): a rank that finishes
a task takes the next one at once, without waiting for a master to answer, so no rank idles and
none is reserved for bookkeeping. Tasks are handed out in the order given (the caller sorts them
largest first). Results are gathered to rank 0 at the end, arrays as raw buffers (Send/Recv) and
metadata by pickle. Ranks that run out of tasks wait in a sleeping poll, not in a spinning
collective, so they do not steal a core from ranks still computing on an oversubscribed node.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Environment variables set by MPI launchers (MPICH/Intel hydra, Open MPI, PMIx, srun steps).
LAUNCHER_VARIABLES = ("PMI_RANK", "PMI_SIZE", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE",
                      "MPI_LOCALNRANKS")

# Added to the task counter to tell every rank to stop taking tasks.
_STOP = 1 << 40
_NEXT, _DONE, _WORK, _COST = range(4)
_TAG_META, _TAG_DATA = 11, 12
_POLL_SECONDS = 0.01


def launched_by_mpi() -> bool:
    """Whether this process was started by an MPI launcher (mpiexec, mpirun, srun with PMI)."""
    return any(v in os.environ for v in LAUNCHER_VARIABLES)


@dataclass
class Context:
    """This process's place in the run: rank and size, and the communicator (None when serial)."""

    rank: int = 0
    size: int = 1
    comm: Any = None

    @property
    def is_root(self) -> bool:
        return self.rank == 0

    def all_true(self, flag: bool) -> bool:
        """True on every rank if flag is true on every rank."""
        if self.comm is None:
            return bool(flag)
        from mpi4py import MPI

        return bool(self.comm.allreduce(bool(flag), op=MPI.LAND))

    def bcast(self, obj: Any) -> Any:
        """Rank 0's obj on every rank."""
        return obj if self.comm is None else self.comm.bcast(obj, root=0)

    def bcast_int(self, value: int) -> int:
        """Rank 0's integer on every rank; the others wait sleeping, not spinning (rank 0 may
        take a while, e.g. writing the results file)."""
        if self.comm is None:
            return int(value)
        buf = np.array([value], dtype=np.int64)
        request = self.comm.Ibcast(buf, root=0)
        while not request.Test():
            time.sleep(_POLL_SECONDS)
        return int(buf[0])

    def gather(self, obj: Any) -> list | None:
        """The list of every rank's obj on rank 0 (None elsewhere)."""
        return [obj] if self.comm is None else self.comm.gather(obj, root=0)

    def abort(self, message: str, exc: BaseException | None = None) -> None:
        """Print message (and exc's traceback) to stderr and end every rank of the job now.

        Under MPI this calls MPI_Abort, so ranks waiting for this one do not hang until the
        wall-clock limit; serially it returns and the caller exits non-zero.
        """
        if exc is not None:
            traceback.print_exception(exc, file=sys.stderr)
        prefix = f"rank {self.rank}: " if self.size > 1 else ""
        sys.stderr.write(f"{prefix}{message}\n")
        sys.stderr.flush()
        if self.comm is not None:
            self.comm.Abort(1)


def start(use_mpi: bool | None = None) -> Context:
    """The run's context: MPI when launched by an MPI launcher (or use_mpi), serial otherwise
    or when mpi4py cannot be imported."""
    if use_mpi is None:
        use_mpi = launched_by_mpi()
    if not use_mpi:
        return Context()
    try:
        from mpi4py import MPI
    except ImportError:
        return Context()
    comm = MPI.COMM_WORLD
    return Context(rank=comm.Get_rank(), size=comm.Get_size(), comm=comm)


class TaskQueue:
    """Task indices 0..n-1, each handed to exactly one rank, plus shared progress counters.

    Serially a plain counter; under MPI four int64 slots in a window on rank 0 (next task, tasks
    done, work done, estimated cost done), changed only by atomic fetch-and-op.
    """

    def __init__(self, ctx: Context, n_tasks: int):
        self.ctx = ctx
        self.n_tasks = n_tasks
        self.stopped = False
        self._local = np.zeros(4, dtype=np.int64)
        self._win = None
        if ctx.comm is not None:
            from mpi4py import MPI

            itemsize = MPI.INT64_T.Get_size()
            self._win = MPI.Win.Allocate(4 * itemsize if ctx.is_root else 0, itemsize,
                                         comm=ctx.comm)
            if ctx.is_root:
                np.frombuffer(self._win.tomemory(), dtype=np.int64)[:] = 0
            ctx.comm.Barrier()
            self._win.Lock_all()

    def _fetch_add(self, slot: int, value: int) -> int:
        if self._win is None:
            old = int(self._local[slot])
            self._local[slot] += value
            return old
        from mpi4py import MPI

        origin = np.array([value], dtype=np.int64)
        result = np.zeros(1, dtype=np.int64)
        self._win.Fetch_and_op(origin, result, 0, slot, MPI.SUM)
        self._win.Flush(0)
        return int(result[0])

    def next(self) -> int | None:
        """The next task for this rank, or None when all are taken or a stop was requested."""
        if self.stopped:
            return None
        value = self._fetch_add(_NEXT, 1)
        if value >= _STOP:
            self.stopped = True
            return None
        return value if value < self.n_tasks else None

    def request_stop(self) -> None:
        """Make every rank's next call to next() return None."""
        self._fetch_add(_NEXT, _STOP)
        self.stopped = True

    def record(self, work: int, cost: int) -> None:
        """Count one finished task, its work (e.g. spheres) and its estimated cost."""
        self._fetch_add(_DONE, 1)
        self._fetch_add(_WORK, work)
        self._fetch_add(_COST, cost)

    def counters(self) -> tuple[int, int, int]:
        """(tasks done, work done, cost done) over all ranks."""
        return self._fetch_add(_DONE, 0), self._fetch_add(_WORK, 0), self._fetch_add(_COST, 0)

    def close(self) -> None:
        if self._win is not None:
            self._win.Unlock_all()
            self._win.Free()
            self._win = None


@dataclass
class TaskResult:
    """What one task produced: JSON-able metadata, named numpy arrays, and its work count."""

    meta: dict
    arrays: dict[str, np.ndarray]
    work: int = 0


@dataclass
class RankTiming:
    """How one rank spent the run: seconds computing, seconds in the loop, tasks done."""

    busy: float
    wall: float
    tasks: int

    @property
    def idle(self) -> float:
        return max(0.0, self.wall - self.busy)


@dataclass
class RunOutcome:
    """On rank 0: every task's result by task index, and each rank's timing (elsewhere empty)."""

    results: dict[int, TaskResult] = field(default_factory=dict)
    timings: list[RankTiming] = field(default_factory=list)
    stopped: bool = False


def run_tasks(ctx: Context, costs: Sequence[int],
              compute: Callable[[int, Callable[[], None]], TaskResult], *,
              stop_requested: Callable[[], bool] = lambda: False,
              on_progress: Callable[[int, int, int], None] | None = None) -> RunOutcome:
    """Run every task once over all ranks, dynamically, in the order of decreasing cost.

    compute(task, poll) runs on whichever rank takes the task; it should call poll() now and
    then during long work (poll passes a stop request on to the other ranks and, on rank 0,
    reports progress). stop_requested() is checked on every rank before the first task, then
    before each task and in poll: once true on any rank, no rank starts another task.
    on_progress(done, work, cost_done) runs on rank 0. The results come back on rank 0 whatever
    rank computed them.
    """
    order = sorted(range(len(costs)), key=lambda i: (-costs[i], i))
    queue = TaskQueue(ctx, len(order))
    local: dict[int, TaskResult] = {}
    busy = 0.0
    t0 = time.perf_counter()

    def poll() -> None:
        if not queue.stopped and stop_requested():
            queue.request_stop()
        if ctx.is_root and on_progress is not None:
            on_progress(*queue.counters())

    # A stop asked for before the tasks begin, on any rank (a rank may start its loop before
    # the one that has the request), means that no rank starts a task.
    if not ctx.all_true(not stop_requested()):
        queue.stopped = True
    # No try/finally around the loop: freeing the window is collective, and after an exception
    # the caller aborts the whole job instead.
    while True:
        if stop_requested() and not queue.stopped:
            queue.request_stop()
        slot = queue.next()
        if slot is None:
            break
        task = order[slot]
        started = time.perf_counter()
        result = compute(task, poll)
        busy += time.perf_counter() - started
        local[task] = result
        queue.record(result.work, int(costs[task]))
        poll()
    wall_loop = time.perf_counter() - t0
    _wait_for_all(ctx, poll)
    if ctx.is_root and on_progress is not None:
        # The final counts: the last poll while waiting may precede another rank's last record.
        on_progress(*queue.counters())
    stopped = queue.stopped
    queue.close()
    results = _gather_results(ctx, local)
    timings = ctx.gather(RankTiming(busy=busy, wall=wall_loop, tasks=len(local)))
    stopped_anywhere = not ctx.all_true(not stopped)
    if not ctx.is_root:
        return RunOutcome(stopped=stopped_anywhere)
    return RunOutcome(results=results, timings=timings, stopped=stopped_anywhere)


def _wait_for_all(ctx: Context, poll: Callable[[], None]) -> None:
    """Block until every rank has left its task loop, sleeping (not spinning) meanwhile."""
    if ctx.comm is None:
        return
    request = ctx.comm.Ibarrier()
    while not request.Test():
        poll()
        time.sleep(_POLL_SECONDS)


def _gather_results(ctx: Context, local: dict[int, TaskResult]) -> dict[int, TaskResult]:
    """Every rank's results on rank 0: headers by pickle, then each array as a raw buffer."""
    if ctx.comm is None:
        return dict(local)
    comm = ctx.comm
    if not ctx.is_root:
        headers = [(task, r.meta, r.work, [(name, a.dtype.str, a.shape)
                                           for name, a in r.arrays.items()])
                   for task, r in local.items()]
        comm.send(headers, dest=0, tag=_TAG_META)
        for r in local.values():
            for a in r.arrays.values():
                comm.Send(np.ascontiguousarray(a), dest=0, tag=_TAG_DATA)
        return {}
    results = dict(local)
    for source in range(1, ctx.size):
        for task, meta, work, specs in comm.recv(source=source, tag=_TAG_META):
            arrays = {}
            for name, dtype, shape in specs:
                buf = np.empty(shape, dtype=np.dtype(dtype))
                comm.Recv(buf, source=source, tag=_TAG_DATA)
                arrays[name] = buf
            results[task] = TaskResult(meta=meta, arrays=arrays, work=work)
    return results
