"""The sweep: many packings per case over MPI ranks, profiles gathered into one HDF5 file.

    mpiexec -n N python -m packbed.sweep [CONFIG.yaml] [-o OUT.h5] [--resume] [--overwrite]
                                         [--dry-run] [--print-config] [--quiet] [--verbose]
                                         [--stop-file PATH]

Packing (case c, replica r) is built from SeedSequence([base_seed, c, r]) on whichever rank takes
it, checked, analysed, and saved at once to the checkpoint store OUT.h5.partial/; rank 0 assembles
the results file in (case, replica) order, so the file is the same whatever the number of ranks,
the order of completion, or interruptions resumed with --resume.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import shlex
import signal
import sys
import time
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from packbed import __version__, parallel
from packbed import analysis as _analysis
from packbed import packing as engine
from packbed.analysis import (
    BAND_ARRAYS,
    WINDOW_NO_PACKING,
    analyse,
    assembly_bytes,
    band_edges_of,
    derived_adhesion,
    ensemble,
    estimate_spheres,
    margin,
    packing_memory,
    result_bytes,
    result_names,
    shallow_bed,
    stack,
    target_figure,
)
from packbed.check import check
from packbed.config import (
    DEFAULT_CONFIG_YAML,
    Case,
    ConfigError,
    SweepConfig,
    case_parameters,
    config_fingerprint,
    expand_cases,
    fingerprinted_parameters,
    load_config,
    packing_fingerprints,
    parameter_differences,
)
from packbed.io import (
    CHECKPOINT_SCHEMA_VERSION,
    PARTICLE_ARRAYS,
    CaseData,
    CheckpointStore,
    open_results,
    write_results,
)
from packbed.packing import (
    WALL_K_REASON,
    DepositionError,
    build_packing,
    format_bytes,
    report_hint,
)
from packbed.quantities import signature_differences, summary_names
from packbed.steady import fmt_z, significant

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_SIGINT = 130
EXIT_INTERRUPTED = 75  # EX_TEMPFAIL: stopped by a signal, resumable (the SLURM scripts requeue)

# --dry-run times pilot packings of each case on this machine: packings 0, 1, ... until this
# many seconds have passed (at least one), capped at PILOT_MAX_SPHERES spheres each (a larger
# packing is timed per sphere); a replicas: auto case builds its first `min` packings whole.
PILOT_SECONDS = 0.5
PILOT_MAX_SPHERES = 30_000
_BYTES_PER_SPHERE = 8 * 3 + 8 + 2 + 1 + 4 * 3  # centers, radii, size_class, status, supports
DEFAULT_OUTPUT_NAME = "packbed-default.h5"


class SweepError(Exception):
    """A problem that stops the sweep before it computes (output exists, foreign checkpoint)."""


class TaskError(RuntimeError):
    """A packing failed; the message names the case, the replica and the seed.

    recordable: the packing itself failed (the engine gave up on a sphere, or check() refused
    the bed), which on_failure: record may store instead of ending the sweep; anything else is a
    defect of packbed and always ends it. sphere, position: the engine's failing sphere."""

    def __init__(self, message: str, *, recordable: bool = False, error: str = "",
                 sphere: int | None = None, position=None):
        super().__init__(message)
        self.recordable = recordable
        self.error = error or message
        self.sphere = sphere
        self.position = position


class Interrupted(KeyboardInterrupt):
    """A second stop signal: drop the packings in hand and end the job at once."""


# ---------------------------------------------------------------------------------------------
# One packing: build, check, analyse


def case_name(case: Case) -> str:
    """'case 3', or 'case 3 (its label)' where the label says more."""
    name = f"case {case.index}"
    return name if case.label == name else f"{name} ({case.label})"


def seed_entropy(cfg: SweepConfig, case: Case, replica: int) -> list[int]:
    """The SeedSequence entropy of packing (case, replica): [base_seed, case index, replica]."""
    return [cfg.base_seed, case.index, replica]


def memory_problem(cases: list[Case], *, assembles: bool) -> str | None:
    """The first case whose packings (build, check() and analysis) cannot fit in this rank's
    memory or under its max_memory (packbed.packing.memory_problem), or, on the rank that
    assembles the results (assembles), whose results cannot be assembled in its memory; as
    one line; None if all fit."""
    available = engine.available_memory()
    for case in cases:
        problem = engine.memory_problem(case.packing_spec(), available, packing_memory(case))
        if problem is not None:
            return f"{case_name(case)}: {problem}"
    if assembles and available is not None:
        for case in cases:
            need = assembly_bytes(case, case.replicas)
            if need > available:
                return (f"{case_name(case)}: assembling its {case.replicas:,} packings' "
                        f"results needs about {format_bytes(need)} on rank 0 "
                        f"({format_bytes(result_bytes(case))} a packing, most of it the x "
                        f"profile of each height band: {band_edges_of(case).size - 1:,} bands "
                        f"of {case.params.analysis.n_points:,} points), more than the "
                        f"{format_bytes(available)} of memory available: use fewer replicas "
                        "or profile points (analysis.n_points or dx), or a lower container "
                        "(bands are one largest diameter high)")
    return None


# ---------------------------------------------------------------------------------------------
# replicas: auto, decided batch by batch from the packings done


@dataclasses.dataclass(frozen=True)
class AutoDecision:
    """Where a case's replicas: auto stands after its packings 0..n-1: the figure compared
    with the target, and whether the case is finished (reached, or at max)."""

    n: int
    figure: float
    final: bool
    reached: bool


def decide(case: Case, n: int, figure: float) -> tuple[AutoDecision, int]:
    """The decision after packings 0..n-1 and the number of packings to have next: n when
    the target is reached or n is the case's max, else the next batch (up to max)."""
    auto = case.auto
    reached = bool(figure <= auto.target_se)  # nan (fewer than two packings): not reached
    final = reached or n >= auto.max
    decision = AutoDecision(n=n, figure=figure, final=final, reached=reached)
    return decision, n if final else min(n + auto.batch, auto.max)


def auto_attrs(case: Case, decision: AutoDecision | None) -> dict[str, object]:
    """The results file's record of a case's replicas: auto (nothing for a fixed number)."""
    if case.auto is None:
        return {"replicas_rule": "fixed"}
    return {"replicas_rule": "auto", "target_se": case.auto.target_se,
            "target_quantity": case.auto.quantity, "target_reached": decision.reached,
            "target_figure": decision.figure, "replicas_min": case.auto.min,
            "replicas_max": case.auto.max, "replicas_batch": case.auto.batch}


def build_and_analyse(cfg: SweepConfig, case: Case, replica: int, poll=None):
    """Build packing (case, replica) from its own seed, check it, analyse it.

    Returns (packing, arrays, meta); raises TaskError naming the task if anything fails,
    including a packing that does not pass check().
    """
    entropy = seed_entropy(cfg, case, replica)
    where = f"{case_name(case)} replica {replica} (seed {entropy})"
    spec = case.packing_spec()
    try:
        rng = np.random.default_rng(np.random.SeedSequence(entropy))
        progress = None if poll is None else (lambda n, seconds: poll())
        packing = build_packing(spec, rng, progress=progress)
        started = time.perf_counter()
        report = check(packing)
        if report.ok:
            arrays = analyse(case, packing, report.contacts)
        analysis_seconds = time.perf_counter() - started
    except KeyboardInterrupt:
        raise
    except DepositionError as exc:
        raise TaskError(f"{where}: {exc}. {report_hint(spec)}", recordable=True, error=str(exc),
                        sphere=exc.sphere, position=exc.position) from exc
    except Exception as exc:
        if _interrupted(exc):
            raise KeyboardInterrupt(str(exc)) from exc
        raise TaskError(f"{where}: {type(exc).__name__}: {exc}") from exc
    if not report.ok:
        problems = "the packing failed check(): " + "; ".join(report.problems)
        raise TaskError(f"{where}: {problems}", recordable=True, error=problems)
    meta = {"case": case.index, "replica": replica, "stop_reason": packing.stop_reason,
            "build_seconds": packing.seconds, "analysis_seconds": analysis_seconds}
    return packing, arrays, meta


def _caused_by(exc: BaseException | None, kind: type[BaseException]) -> bool:
    """Whether exc or an exception in its chain of causes and contexts is a kind."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, kind):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _interrupted(exc: BaseException) -> bool:
    """Whether exc stems from a KeyboardInterrupt: Ctrl-C inside a compiled kernel can come
    back as a SystemError ("returned a result with an exception set") whose cause it is."""
    return _caused_by(exc, KeyboardInterrupt)


def failure_meta(case: Case, replica: int, exc: TaskError, seconds: float) -> dict:
    """The checkpoint record of a failed packing (on_failure: record): what failed and where."""
    position = None if exc.position is None else [float(v) for v in exc.position]
    return {"case": case.index, "replica": replica, "failed": True, "error": exc.error,
            "sphere": -1 if exc.sphere is None else int(exc.sphere), "position": position,
            "stop_reason": "failed", "build_seconds": seconds, "analysis_seconds": 0.0}


# ---------------------------------------------------------------------------------------------
# Assembling the results file on rank 0


def failures_of(cfg: SweepConfig, case: Case, metas: list[dict]) -> dict[str, np.ndarray]:
    """The failures group of a case: which packings failed, with their seeds, errors, failing
    sphere (-1: none, check() refused the bed) and its last position (NaN where unknown)."""
    nan3 = [math.nan] * 3
    return {
        "replica": np.array([m["replica"] for m in metas], dtype=np.int64),
        "seed_entropy": np.array([seed_entropy(cfg, case, m["replica"]) for m in metas],
                                 dtype=np.int64).reshape(-1, 3),
        "error": np.array([m["error"] for m in metas], dtype=object),
        "sphere": np.array([m["sphere"] for m in metas], dtype=np.int64),
        "last_position": np.array([m["position"] or nan3 for m in metas],
                                  dtype=np.float64).reshape(-1, 3),
        "build_seconds": np.array([m["build_seconds"] for m in metas]),
        "rank": np.array([m["rank"] for m in metas], dtype=np.int64),
        "session": np.array([m["session"] for m in metas], dtype=np.int64),
    }


def case_data(cfg: SweepConfig, case: Case, rows: list[tuple[dict, dict]], store,
              decision: AutoDecision | None = None):
    """The io.CaseData of one case from its (meta, arrays) rows in replica order (packings
    0..len(rows)-1); decision: where its replicas: auto ended.

    Failed packings (on_failure: record) go into the case's failures group and nowhere else:
    every per-packing dataset and statistic is over the packings that were built and checked.
    """
    n_packings = len(rows)
    failed = [m for m, _ in rows if m.get("failed")]
    rows = [(m, a) for m, a in rows if not m.get("failed")]
    if failed and cfg.on_failure != "record":
        raise SweepError(f"{case_name(case)}: the checkpoints hold {len(failed)} "
                         "failed packing(s) recorded under on_failure: record, and this run has "
                         "on_failure: abort: resume with --on-failure record to keep them out of "
                         "the statistics, or --overwrite to start afresh")
    spec = case.packing_spec()
    common = {"index": case.index, "label": case.label, "parameters": case_parameters(case),
              "x": case.positions(), "z": case.heights(), "bands": band_edges_of(case),
              "datasets": derived_adhesion(case) or {},
              "failures": failures_of(cfg, case, failed) if failed else None}
    counts = {"replicas": n_packings, "n_analysed": len(rows), "n_failed": len(failed),
              "diameter": 2.0 * spec.sizes.max_radius,
              "swept": ", ".join(p for p, _ in case.swept)}
    if not rows:  # every packing failed (on_failure: record): the failures and no figure
        return CaseData(**common, per_packing={}, summaries={}, distance=None, particles=None,
                        timing={name: np.zeros(0) for name in ("build_seconds",
                                                               "analysis_seconds")},
                        replica=np.zeros(0, dtype=np.int64),
                        attrs={**counts, "window_rule": WINDOW_NO_PACKING,
                               **auto_attrs(case, decision)})
    metas = [m for m, _ in rows]
    analysed = np.array([m["replica"] for m in metas], dtype=np.int64)
    results = ensemble(case, [a for _, a in rows])
    per_packing = dict(results.per_packing)
    per_packing["seed_entropy"] = np.array(
        [seed_entropy(cfg, case, int(r)) for r in analysed], dtype=np.int64)
    per_packing["stop_reason"] = np.array([m["stop_reason"] for m in metas])
    timing = {
        "build_seconds": np.array([m["build_seconds"] for m in metas]),
        "analysis_seconds": np.array([m["analysis_seconds"] for m in metas]),
        "rank": np.array([m["rank"] for m in metas], dtype=np.int64),
        "session": np.array([m["session"] for m in metas], dtype=np.int64),
    }
    particles = None
    if cfg.output.save_particles:
        def particles(replica: int, index: int = case.index):
            return store.load(index, replica, PARTICLE_ARRAYS)[1]
    return CaseData(**common, per_packing=per_packing, summaries=results.summaries,
                    timing=timing, distance=results.distance, particles=particles,
                    replica=analysed,
                    attrs={**counts, **results.attrs, **auto_attrs(case, decision)})


# ---------------------------------------------------------------------------------------------
# Command line, progress, signals


class _Parser(argparse.ArgumentParser):
    """argparse that prints (help, usage errors) on rank 0 only."""

    rank = 0

    def _print_message(self, message, file=None):
        if self.rank == 0:
            super()._print_message(message, file)


def build_parser(rank: int = 0) -> argparse.ArgumentParser:
    parser = _Parser(
        prog="python -m packbed.sweep",
        description="Run an ensemble of sphere packings (under mpiexec: over all ranks) and "
                    "write their porosity profiles, means and standard errors to one HDF5 file.",
        epilog="Without CONFIG a small built-in default runs (the paper's Fig. 2 case); "
               "--print-config shows it. Exit status: 0 done, 1 failed, 2 bad config or "
               "arguments, 75 stopped by a signal (resume with --resume).")
    parser.rank = rank
    parser.add_argument("config", nargs="?", type=Path, help="sweep config (YAML)")
    parser.add_argument("-o", "--output", type=Path,
                        help=f"results file (default: CONFIG's name with .h5, or "
                             f"{DEFAULT_OUTPUT_NAME})")
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted run from OUTPUT.partial/ (starts afresh "
                             "if there is none)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing results file (and discard checkpoints "
                             "unless --resume)")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the cases and tasks with estimates of time (from pilot "
                             "packings built and timed here) and memory; write nothing")
    parser.add_argument("--ranks", type=int, metavar="N",
                        help="with --dry-run: the number of ranks to estimate for (default: "
                             "the ranks of this run)")
    parser.add_argument("--print-config", action="store_true",
                        help="print the built-in default config (YAML with comments) and exit")
    parser.add_argument("--on-failure", choices=("abort", "record"),
                        help="what a failed packing does (overrides the config's on_failure): "
                             "abort the sweep, or record it in the results file and go on")
    parser.add_argument("--stop-file", type=Path, metavar="PATH",
                        help="stop as on SIGUSR1 once PATH exists (rank 0 checks about once a "
                             "second); jobs/sweep.sbatch uses OUTPUT.stop")
    loud = parser.add_mutually_exclusive_group()
    loud.add_argument("-q", "--quiet", action="store_true",
                      help="print errors and warnings only (a failed packing is a warning)")
    loud.add_argument("-v", "--verbose", action="store_true",
                      help="also print a line per finished packing (from each rank)")
    return parser


def _span(seconds: float) -> str:
    """A duration for estimates: '0.42 s', '27 s' below a minute, else H:MM:SS."""
    if math.isfinite(seconds) and seconds < 59.5:
        return f"{seconds:.2g} s" if seconds < 10 else f"{seconds:.0f} s"
    return _hms(seconds)


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = round(seconds)
    return f"{seconds // 3600:d}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class Progress:
    """Progress lines on rank 0: packings done / total, spheres per second, elapsed, ETA.

    One object spans a run's rounds (a replicas: auto sweep has one per batch): elapsed time and
    rate count from the first round, and with auto cases the total is what is planned so far
    (up to the cases' max), so a batch's end is not a run's 100 %."""

    def __init__(self, *, enabled: bool, interval: float, auto_max: int | None = None):
        self.enabled, self.interval, self.auto_max = enabled, interval, auto_max
        self.start = time.perf_counter()
        self.last = -math.inf
        self.shown = -1
        self.total = self.prior = self.total_cost = 0
        self.work_before = 0  # spheres of the rounds before this one
        self.first: tuple[float, int] | None = None  # (time, cost done) at the round's first line

    def round(self, total: int, prior: int, total_cost: int) -> None:
        """A new round: total packings planned, prior of them done before it, its cost."""
        self.total, self.prior, self.total_cost = total, prior, total_cost
        self.first, self.shown = None, -1

    def end_round(self, work: int) -> None:
        """The round's spheres, counted in the rate of the rounds after it."""
        self.work_before += work

    def __call__(self, done: int, work: int, cost: int, *, force: bool = False) -> None:
        now = time.perf_counter()
        if not self.enabled or done == 0:
            return
        # A line per interval while packings finish, a heartbeat every 10 intervals otherwise.
        wait = self.interval if done != self.shown else 10.0 * self.interval
        if (now - self.last < wait and not force) or (force and done == self.shown):
            return  # a forced line (a round's end) only when it says something new
        self.last, self.shown = now, done
        elapsed = now - self.start
        rate = (self.work_before + work) / elapsed if elapsed > 0 else 0.0
        # The remaining time from the pace since the round's first line, not its start: the
        # first packings of a run may wait for a slow rank's kernels.
        eta = "--"
        if self.first is None:
            self.first = (now, cost)
        elif cost > self.first[1]:
            pace = (now - self.first[0]) / (cost - self.first[1])
            eta = _hms(pace * (self.total_cost - cost))
        finished = self.prior + done
        if self.auto_max is None:
            count = f"[{finished}/{self.total}] {100.0 * finished / self.total:5.1f}%"
        else:
            count = f"[{finished}/{self.total} planned so far, up to {self.auto_max}]"
            eta += " (this batch)"
        sys.stderr.write(f"{count}  {rate:,.0f} spheres/s  elapsed {_hms(elapsed)}  "
                         f"ETA {eta}\n")
        sys.stderr.flush()


class StopSignals:
    """SIGTERM/SIGUSR1, or a stop file: the first asks to stop after the packings in hand; a
    second signal at least REPEAT_SECONDS later drops them and ends the job at once (130).

    Installed first thing in main(), before MPI starts, so a signal during start-up or the
    resume scan is kept and honoured when the tasks begin. Copies of one signal arriving within
    REPEAT_SECONDS count once: under SLURM the time limit and scancel signal every rank directly
    and again through the launcher (mpiexec and srun pass on the TERM they receive themselves).
    The stop file (--stop-file, which jobs/sweep.sbatch touches on SIGUSR1) works before Python
    has even started: rank 0 checks for it when the tasks begin and about once a second.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1)
    REPEAT_SECONDS = 5.0
    FILE_CHECK_SECONDS = 1.0

    def __init__(self):
        self.rank: int | None = None  # set once known; messages come from rank 0 only
        self.quiet = False
        self.stop_file: Path | None = None
        self.received: str | None = None
        self._at = -math.inf
        self._announced = False
        self._file_checked = -math.inf

    def __enter__(self) -> StopSignals:
        self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def configure(self, rank: int, quiet: bool, stop_file: Path | None) -> None:
        """Set what is known after start-up; announce a signal that came before."""
        self.rank, self.quiet, self.stop_file = rank, quiet, stop_file
        self._announce()

    def _announce(self) -> None:
        if self.received is None or self._announced or self.rank is None:
            return
        self._announced = True
        if self.rank == 0 and not self.quiet:
            sys.stderr.write(f"{self.received} received: finishing the packings in hand, then "
                             f"saving and stopping (a second signal, {self.REPEAT_SECONDS:g} s "
                             "or more later, stops at once)\n")
            sys.stderr.flush()

    def _handle(self, signum, frame) -> None:
        now = time.monotonic()
        name = signal.Signals(signum).name
        if self.received is not None and now - self._at < self.REPEAT_SECONDS:
            return  # the same stop delivered again (directly and through the launcher)
        if self.received is not None:
            raise Interrupted(f"second stop signal ({name}): dropped the packing in hand")
        self.received, self._at = name, now
        self._announce()

    def __call__(self) -> bool:
        if self.received is None and self.stop_file is not None and self.rank == 0:
            now = time.monotonic()
            if now - self._file_checked >= self.FILE_CHECK_SECONDS:
                self._file_checked = now
                if self.stop_file.exists():
                    self.received, self._at = f"stop file {self.stop_file}", now
                    self._announce()
        return self.received is not None

    def remove_honoured_file(self) -> Path | None:
        """Remove the stop file if it is what stopped this run (else the resume command it
        prints would stop again at once); return it, or None."""
        if self.stop_file is None or self.received != f"stop file {self.stop_file}":
            return None
        self.stop_file.unlink(missing_ok=True)
        return self.stop_file


def _resume_command(ctx: parallel.Context, argv: list[str]) -> str:
    args = [a for a in argv if a != "--resume"] + ["--resume"]
    launcher = f"mpiexec -n {ctx.size} " if ctx.size > 1 else ""
    return f"{launcher}python -m packbed.sweep {shlex.join(args)}"


def _default_output(config: Path | None) -> Path:
    return Path(config.stem + ".h5") if config is not None else Path(DEFAULT_OUTPUT_NAME)


def _slurm_job_id() -> str:
    if "SLURM_ARRAY_JOB_ID" in os.environ:
        return f"{os.environ['SLURM_ARRAY_JOB_ID']}_{os.environ.get('SLURM_ARRAY_TASK_ID', '')}"
    return os.environ.get("SLURM_JOB_ID", "")


@dataclasses.dataclass(frozen=True)
class Pilot:
    """What --dry-run measured of a case: seconds per packing (build, check, analysis) on this
    machine, and for replicas: auto the replicas the target is expected to take."""

    seconds: float
    packings: int
    capped: bool
    figure: float = math.nan  # auto: the target's standard error over the pilot packings
    replicas: int | None = None  # auto: the expected number of packings


def needed_replicas(case: Case, n: int, figure: float) -> float:
    """The packings the target needs: the standard error falls as 1/sqrt(n), so
    n (figure / target_se)^2 from a pilot of n packings (nan without a figure)."""
    return n * (figure / case.auto.target_se) ** 2


def expected_replicas(case: Case, n: int, figure: float) -> int:
    """The replicas the target is expected to take: needed_replicas rounded up to the next
    count the sweep decides at, and at most max."""
    counts = case.auto.counts()
    if not math.isfinite(figure):
        return counts[-1]
    need = needed_replicas(case, n, figure)
    return next((c for c in counts if c >= need), counts[-1])


def pilot(cfg: SweepConfig, case: Case) -> Pilot:
    """Time pilot packings of the case here (see PILOT_SECONDS); for replicas: auto, its first
    min packings, whose standard error gives the expected replicas."""
    spec_cap = case.params.stopping.max_spheres
    estimate = estimate_spheres(case)
    capped = estimate > PILOT_MAX_SPHERES and case.auto is None
    timed = case
    if capped:
        # A wide bed is timed on a smaller floor of the same height, so that its spheres meet
        # the bed they meet in the run (the first 30,000 spheres on a wide floor only land on
        # it: 5 times too fast for a thin layer of fines); what is still too many is capped.
        p = case.params
        shrink = min(1.0, math.sqrt(PILOT_MAX_SPHERES / estimate))
        least = 2.2 * margin(case)  # a little over the smallest measurable side
        box = dataclasses.replace(
            p.box, lx=min(p.box.lx, max(least, p.box.lx * shrink)),
            ly=min(p.box.ly, max(least, p.box.ly * shrink)))
        points = max(2, round((p.analysis.n_points - 1) * box.lx / p.box.lx) + 1)
        stopping = dataclasses.replace(p.stopping, max_spheres=min(
            PILOT_MAX_SPHERES, spec_cap or PILOT_MAX_SPHERES))
        timed = dataclasses.replace(case, params=dataclasses.replace(
            p, box=box, stopping=stopping,
            analysis=dataclasses.replace(p.analysis, n_points=points, dx=None)))
    # A pilot is timed, not judged: the case's max_memory is for its own packings (the dry run
    # reports their estimate), not for a pilot that may be larger than a capped one.
    timed = dataclasses.replace(timed, params=dataclasses.replace(
        timed.params, stopping=dataclasses.replace(timed.params.stopping, max_memory=None)))
    wanted = case.auto.min if case.auto is not None else None
    rows, times, spheres, replica, failed = [], [], 0, 0, 0
    while (len(rows) < wanted) if wanted else (not rows or sum(times) < PILOT_SECONDS):
        started = time.perf_counter()
        try:
            packing, arrays, _ = build_and_analyse(cfg, timed, replica)
        except TaskError as exc:
            # Under on_failure: record a failed pilot is what the run will record: go on, but
            # not without end (a case whose every packing fails is an error of the run too).
            failed += 1
            if cfg.on_failure != "record" or not exc.recordable or failed > 2 + 2 * len(rows):
                reduced = timed.params.box != case.params.box
                floor = (f", built on a floor reduced to {timed.params.box.lx:g} x "
                         f"{timed.params.box.ly:g} for timing (not the run's packing)"
                         if reduced else "")
                raise TaskError(f"a pilot packing of --dry-run failed ({failed} of "
                                f"{failed + len(rows)}{floor}): {exc}",
                                recordable=exc.recordable, error=exc.error, sphere=exc.sphere,
                                position=exc.position) from exc
            replica += 1
            continue
        replica += 1
        times.append(time.perf_counter() - started)
        spheres += packing.n_spheres
        rows.append(arrays)
    seconds = float(np.mean(times))  # the sweep's time is the sum: the mean, not the median
    if capped:
        seconds *= estimate / (spheres / len(rows))
    if case.auto is None:
        return Pilot(seconds=seconds, packings=len(rows), capped=capped)
    figure = target_figure(case, {k: stack(rows, k) for k in BAND_ARRAYS},
                           stack(rows, "bed_top"))
    return Pilot(seconds=seconds, packings=len(rows), capped=False, figure=figure,
                 replicas=expected_replicas(case, len(rows), figure))


def load_kernels(cases: list[Case]) -> float:
    """Seconds to load (on a machine's first run: compile) the kernels, for a run and a dry run:
    a packing of 20 spheres of each case, checked and analysed, none of it a task of the run (a
    failure is ignored: the case's own packings will report theirs)."""
    started = time.perf_counter()
    for case in cases:
        try:
            packing = engine.build_packing(
                dataclasses.replace(case.packing_spec(), max_spheres=20, max_memory=None),
                np.random.default_rng(0))
        except engine.DepositionError:
            continue
        _analysis.analyse(case, packing, check(packing).contacts)
    return time.perf_counter() - started


def _process_age() -> float:
    """Seconds since this process started (Linux /proc; 0 where unknown): Python, numpy,
    numba and packbed imported, what every rank of a sweep spends before its first packing."""
    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            ticks = int(fh.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
        return max(0.0, uptime - ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return 0.0


def _dry_run(ctx: parallel.Context, cfg: SweepConfig, cases: list[Case], ranks: int,
             verbose: bool) -> str | None:
    """--dry-run: every rank of the run times its own pilots at once, so ranks that share a
    node's cores and memory are timed as they will run; rank 0 prints the means."""
    imports = _process_age()
    warm = load_kernels(cases)
    measured = ctx.gather((imports, warm, [pilot(cfg, c) for c in cases]))
    if ctx.is_root:
        # Every rank builds the same pilot packings (the same seeds): their times are averaged,
        # and a replicas: auto figure is that of one rank's pilot (rank 0's; all are equal).
        pilots = [dataclasses.replace(
            mine, seconds=float(np.mean([m[2][k].seconds for m in measured])))
            for k, mine in enumerate(measured[0][2])]
        return _print_dry_run(cfg, cases, pilots, max(m[0] for m in measured),
                              max(m[1] for m in measured), ranks, verbose, ctx.size)
    return None


def _print_dry_run(cfg: SweepConfig, cases: list[Case], pilots: list[Pilot], imports: float,
                   warm: float, ranks: int, verbose: bool, timed_on: int) -> str | None:
    """Print the dry run's report; return the memory refusal the run would meet (None: none)."""
    estimates = [estimate_spheres(c) for c in cases]
    counts = [c.replicas if p.replicas is None else p.replicas
              for c, p in zip(cases, pilots, strict=True)]
    n_packings = sum(counts)
    spheres = sum(n * e for n, e in zip(counts, estimates, strict=True))
    profile_bytes = sum(n * c.params.analysis.n_points * 8 * 1.5
                        for n, c in zip(counts, cases, strict=True))
    auto = any(c.auto for c in cases)
    print(f"{cfg.source}: {len(cases)} case(s), {n_packings} packings"
          f"{' (expected)' if auto else ''}, about {spheres:,} spheres in all (estimated)")
    memory = [packing_memory(c).bytes for c in cases]
    print(f"{'case':>4}  {'replicas':>8}  {'spheres/packing':>15}  {'s/packing':>9}  "
          f"{'memory/packing':>14}  label")
    for c, e, n, p, mem in zip(cases, estimates, counts, pilots, memory, strict=True):
        print(f"{c.index:>4}  {n:>8}  {e:>15,}  {p.seconds:>9.3g}  {format_bytes(mem):>14}  "
              f"{c.label}")
        if c.auto is not None:
            # The pilot's standard error is itself uncertain by about 1/sqrt(2 (n - 1)).
            spread = 1.0 / math.sqrt(2.0 * (p.packings - 1))
            print(f"    replicas: auto, target standard error {c.auto.target_se:g} "
                  f"({c.auto.quantity}): {p.figure:.3g} over a pilot of {p.packings} "
                  f"packings, so about {p.replicas} packings expected (the standard error "
                  f"falls as 1/sqrt(n); decided every {c.auto.batch}, {c.auto.min} to "
                  f"{c.auto.max}); the pilot's figure is uncertain by about "
                  f"{100 * spread:.0f} %, the packings expected by {200 * spread:.0f} %")
            need = needed_replicas(c, p.packings, p.figure)
            if not need <= c.auto.max:  # nan (no figure) too
                at_max = p.figure * math.sqrt(p.packings / c.auto.max)
                print(f"    WARNING: the target is not expected within max = {c.auto.max} "
                      + (f"packings: it needs about {math.ceil(need):,}, and max packings are "
                         f"expected to give {at_max:.3g}" if math.isfinite(need) else
                         "packings: the pilot gives no standard error")
                      + " (raise max or target_se)")
        for line in adhesion_lines(c):
            print(line)
        shallow = shallow_bed(c)
        if shallow is not None:
            print(f"    WARNING: {shallow}")
    core_seconds = sum(n * p.seconds for n, p in zip(counts, pilots, strict=True))
    longest = max(p.seconds for p in pilots)
    per_rank = max(core_seconds / ranks, longest)
    cores = os.cpu_count() or 1
    on = f" on {timed_on} ranks at once" if timed_on > 1 else ""
    timed = sum(p.packings for p in pilots) * timed_on
    print(f"time, calibrated on this machine from {timed} pilot "
          f"packing(s) timed now{on}: about {_span(core_seconds)} of compute in all; on {ranks} "
          f"rank(s) about {math.ceil(n_packings / ranks)} packings and {_span(per_rank)} per "
          f"rank (the longest packing: {_span(longest)}), plus {_span(imports + warm)} "
          f"start-up (imports, loading the kernels; measured now): about "
          f"{_span(per_rank + imports + warm)}")
    if ranks > cores:
        print(f"  (this machine has {cores} cores: per-rank times hold for ranks on cores of "
              "their own, as on a cluster node)")
    size = f"results file: about {profile_bytes / 1e6:,.1f} MB"
    if cfg.output.save_particles:
        size += f" plus {spheres * _BYTES_PER_SPHERE / 1e6:,.0f} MB of particles"
    print(size)
    available = engine.available_memory()
    problem = memory_problem(cases, assembles=True)
    held = engine.resident_memory()
    per_rank = max(memory) + (held or 0)
    assembly = max(assembly_bytes(c, n) for c, n in zip(cases, counts, strict=True))
    print(f"memory: up to {format_bytes(max(memory))} per rank for its largest packing (build, "
          "check() and analysis; a rank holds one at a time)"
          + ("" if held is None else f" beside the {format_bytes(held)} a process holds "
             "already (Python, numpy, the kernels; measured now)")
          + f": {format_bytes(per_rank)} per rank, {format_bytes(per_rank * ranks)} for "
          f"{ranks} rank(s) on one node; rank 0 then assembles each case's results: up to "
          f"{format_bytes(assembly)}; available here: "
          f"{'unknown' if available is None else format_bytes(available)}")
    if problem:
        print(f"REFUSED: {problem} (the run would stop here, before any work)")
    order = sorted(((e, c.index, c, n) for c, e, n in zip(cases, estimates, counts,
                                                           strict=True)),
                   key=lambda t: (-t[0], t[1]))
    print("tasks in hand-out order (largest first):")
    for _, _, c, n in order:
        if verbose:
            for r in range(n):
                print(f"  case {c.index} replica {r}  seed {seed_entropy(cfg, c, r)}")
        else:
            print(f"  case {c.index} replicas 0..{n - 1}  seeds "
                  f"[{cfg.base_seed}, {c.index}, 0..{n - 1}]")
    return problem


# ---------------------------------------------------------------------------------------------
# The run


@dataclasses.dataclass
class _Prepared:
    """What rank 0 found about the output and the checkpoints, shared with every rank."""

    session: int = 0
    done: list = dataclasses.field(default_factory=list)
    notes: list = dataclasses.field(default_factory=list)
    complete: bool = False
    problem: str | None = None


def _results_fingerprint(out: Path) -> str | None:
    """The config fingerprint of a results file (None: not a results file)."""
    try:
        with open_results(out) as results:
            return results["/@attrs"].get("config_fingerprint")
    except OSError:  # not an HDF5 file
        return None


def _same_packings(manifest: dict, cfg: SweepConfig) -> str | None:
    """Whether a store of another config holds packings of this one: the same seed and output
    options and the same cases, with other replica counts or more cases appended (packing
    (case, replica) depends on neither). Returns the note that says so, or None."""
    old, new = manifest.get("packings"), packing_fingerprints(cfg)
    if not old or old["sweep"] != new["sweep"] or new["cases"][:len(old["cases"])] != old["cases"]:
        return None
    added = len(new["cases"]) - len(old["cases"])
    more = f" and {added} case(s) appended" if added else ""
    return ("the config differs from the checkpoints' only in its replicas" + more +
            ": the packings saved are the same and are kept (each is seeded by its case and "
            "replica)")


def _prepare_store(args, cfg: SweepConfig, fingerprint: str, ctx: parallel.Context,
                   n_tasks: int) -> _Prepared:
    """On rank 0: check the output, then open (--resume) or create the checkpoint store."""
    out = args.output
    store = CheckpointStore.for_output(out)
    if out.exists() and not args.overwrite:
        found = _results_fingerprint(out) if args.resume and not store.exists() else None
        if found == fingerprint:
            return _Prepared(notes=[f"{out} is complete: nothing to do"], complete=True)
        if found is not None:
            raise SweepError(f"{out} is a finished run of another config, and its packings are no "
                             "longer saved (the checkpoints are removed once the results file is "
                             "written): a finished run cannot be extended; --overwrite computes "
                             "every packing again, or write to another -o")
        raise SweepError(f"{out} exists: use --overwrite to replace it, or another -o")
    session_info = {"started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                    "n_ranks": ctx.size, "slurm_job_id": _slurm_job_id()}
    if store.exists() and args.resume:
        try:
            manifest = store.read_manifest()
        except (OSError, ValueError) as exc:
            raise SweepError(f"{store.directory}: unreadable manifest ({exc}): use "
                             "--overwrite to discard it and start afresh") from None
        notes = []
        if manifest.get("config_fingerprint") != fingerprint:
            kept = _same_packings(manifest, cfg)
            if kept is None:
                differences = parameter_differences(manifest.get("parameters"), cfg)
                raise SweepError(f"{store.directory} holds checkpoints of a different config "
                                 f"({differences}): use --overwrite to discard them and start "
                                 "afresh")
            notes.append(kept)
        if manifest.get("schema_version") != CHECKPOINT_SCHEMA_VERSION:
            raise SweepError(f"{store.directory} is a checkpoint store of format "
                             f"{manifest.get('schema_version')}, this packbed writes "
                             f"{CHECKPOINT_SCHEMA_VERSION}: use --overwrite to discard it and "
                             "start afresh")
        if manifest.get("packbed_version") != __version__:
            raise SweepError(f"{store.directory} was written by packbed "
                             f"{manifest.get('packbed_version')}, this is {__version__}: "
                             "use --overwrite to discard it and start afresh")
        changed = signature_differences(manifest.get("quantities"))
        if changed is not None:
            raise SweepError(f"{store.directory} holds packings analysed into other quantities "
                             f"than this packbed computes ({changed}): use --overwrite to "
                             "discard them and start afresh")
        notes += [f"{store.directory}/{tail} (computed again)" for tail in store.torn_tails()]
        manifest["sessions"].append(session_info)
        manifest.update(config_fingerprint=fingerprint, packings=packing_fingerprints(cfg),
                        parameters=fingerprinted_parameters(cfg), n_packings=n_tasks)
        store.write_manifest(manifest)
        done = store.keys()
        upto = "up to " if any(c.auto for c in expand_cases(cfg)) else ""
        notes.append(f"resuming: {len(done)} of {upto}{n_tasks} packings found in "
                     f"{store.directory}")
        return _Prepared(session=len(manifest["sessions"]) - 1, done=done, notes=notes)
    if store.exists():
        if not args.overwrite:
            raise SweepError(f"{store.directory} holds an unfinished run: add --resume to "
                             "continue it, or --overwrite to discard it and start afresh")
        store.remove()
    store.create({"packbed_version": __version__, "config_fingerprint": fingerprint,
                  "packings": packing_fingerprints(cfg),
                  "parameters": fingerprinted_parameters(cfg),
                  "config_source": cfg.source, "n_packings": n_tasks,
                  "sessions": [session_info]})
    return _Prepared(notes=["nothing to resume: starting afresh"] if args.resume else [])


def _run(ctx: parallel.Context, argv: list[str], stop: StopSignals) -> int:
    parser = build_parser(ctx.rank)
    args = parser.parse_args(argv)
    if args.ranks is not None and (args.ranks < 1 or not args.dry_run):
        parser.error("--ranks N: a number of ranks >= 1, with --dry-run only")
    stop.configure(ctx.rank, args.quiet, args.stop_file)
    say = (lambda *a: print(*a, file=sys.stderr, flush=True)) if (
        ctx.is_root and not args.quiet) else (lambda *a: None)
    if args.print_config:
        if ctx.is_root:
            sys.stdout.write(DEFAULT_CONFIG_YAML)
        return EXIT_OK

    # Every rank validates the config, and that its packings fit in the memory of its node,
    # before the first collective call.
    error = None
    try:
        cfg = load_config(args.config)
        if args.on_failure is not None:
            cfg = dataclasses.replace(cfg, on_failure=args.on_failure)
        cases = expand_cases(cfg)
    except ConfigError as exc:
        error = str(exc)
    if error is None and not args.dry_run:
        error = memory_problem(cases, assembles=ctx.is_root)
    errors = ctx.gather(error)
    if not ctx.all_true(error is None):
        if ctx.is_root:
            rank, message = next((k, e) for k, e in enumerate(errors) if e is not None)
            where = f" (on rank {rank})" if rank else ""
            sys.stderr.write(f"packbed.sweep: error{where}: {message}\n")
        return EXIT_USAGE
    if args.dry_run:
        refused = _dry_run(ctx, cfg, cases, args.ranks or ctx.size, args.verbose)
        return ctx.bcast_int(EXIT_USAGE if refused else EXIT_OK)

    args.output = args.output or _default_output(args.config)
    fingerprint = config_fingerprint(cfg)
    tasks = [(case, r) for case in cases for r in range(case.replicas)]
    prepared = None
    if ctx.is_root:
        try:
            prepared = _prepare_store(args, cfg, fingerprint, ctx, len(tasks))
        except (SweepError, OSError) as exc:
            prepared = _Prepared(problem=str(exc))
    prepared = ctx.bcast(prepared)
    if prepared.problem is not None:
        if ctx.is_root:
            sys.stderr.write(f"packbed.sweep: error: {prepared.problem}\n")
        return EXIT_USAGE
    for note in prepared.notes:
        say(note)
    if prepared.complete:
        return EXIT_OK
    store = CheckpointStore.for_output(args.output)
    store.start_log(prepared.session, ctx.rank)
    if not ctx.all_true(store.exists()):
        if ctx.is_root:
            sys.stderr.write(f"packbed.sweep: error: some ranks cannot see {store.directory}: "
                             "the output must be on a file system shared by all nodes\n")
        return EXIT_FAILED

    # Every rank keeps the same plan: packings 0..plan[c]-1 of case c are to be had. A fixed
    # case has all its replicas at once; an auto case grows batch by batch, each batch decided
    # by rank 0 from the packings 0..n-1 alone once all of them are done, never from timing.
    have = set(map(tuple, prepared.done))
    plan = {c.index: c.replicas if c.auto is None else c.auto.counts()[0] for c in cases}
    by_index = {c.index: c for c in cases}
    save_particles = cfg.output.save_particles
    rounds = _Rounds(cases, store) if ctx.is_root else None
    todo: list[tuple[Case, int]] = []

    def compute(task: int, poll) -> parallel.TaskResult:
        case, replica = todo[task]
        started = time.perf_counter()
        try:
            packing, arrays, meta = build_and_analyse(cfg, case, replica, poll)
        except TaskError as exc:
            if cfg.on_failure != "record" or not exc.recordable:
                raise
            meta = failure_meta(case, replica, exc, time.perf_counter() - started)
            meta.update(rank=ctx.rank, session=prepared.session)
            store.save(case.index, replica, meta, {})
            sys.stderr.write(f"packbed.sweep: WARNING: rank {ctx.rank}: {exc} (recorded and left "
                             "out of the statistics: on_failure is record)\n")
            return parallel.TaskResult(meta=meta, arrays={}, work=0)
        meta.update(rank=ctx.rank, session=prepared.session)
        extra = {n: getattr(packing, n) for n in PARTICLE_ARRAYS} if save_particles else {}
        store.save(case.index, replica, meta, {**arrays, **extra})
        if args.verbose:
            sys.stderr.write(f"rank {ctx.rank}: case {case.index} replica {replica}: "
                             f"{packing.n_spheres} spheres in {packing.seconds:.2f} s\n")
        return parallel.TaskResult(meta=meta, arrays=arrays, work=packing.n_spheres)

    # The kernels are loaded (on a machine's first run: compiled, minutes) before the tasks, so
    # that no rank's busy time, rate or first packing carries them.
    say("packbed.sweep: loading the compiled kernels (a first run on a machine compiles them: "
        "a few minutes)")
    loaded = load_kernels(cases)
    ctx.all_true(True)
    say(f"packbed.sweep: kernels ready in {_span(loaded)}")
    started = time.perf_counter()
    status, outcome_count = "more", 0
    progress = Progress(enabled=not args.quiet, interval=1.0 if sys.stderr.isatty() else 10.0,
                        auto_max=(sum(c.replicas for c in cases)
                                  if any(c.auto for c in cases) else None))
    while status == "more":
        todo = [(by_index[i], r) for i, n in plan.items() for r in range(n) if (i, r) not in have]
        outcome = None
        if todo:
            costs = [estimate_spheres(case) for case, _ in todo]
            scheduled = sum(plan.values())
            if outcome_count == 0:
                say(f"packbed.sweep: {len(cases)} case(s), {scheduled} packings"
                    f"{' to begin with' if any(c.auto for c in cases) else ''}, {len(todo)} "
                    f"to compute on {ctx.size} rank(s); output {args.output}")
            outcome_count += 1
            progress.round(scheduled, scheduled - len(todo), sum(costs))
            outcome = parallel.run_tasks(ctx, costs, compute, stop_requested=stop,
                                         on_progress=progress)
            have.update((case.index, r) for case, r in todo)
        if ctx.is_root:
            status, plan = rounds.after(outcome, todo, plan, costs if todo else [],
                                        progress if todo else None, say)
        status, plan = ctx.bcast((status, plan))
    wall = time.perf_counter() - started
    code = EXIT_OK
    # The handlers stay on while rank 0 writes: a first signal then lets the write finish.
    if ctx.is_root:
        code = _finish(cfg, cases, args, argv, ctx, store, rounds, plan, status, wall, stop)
    return ctx.bcast_int(code)


class _Rounds:
    """On rank 0: the packings each round brought, the ranks' timings summed over the rounds,
    and the replicas: auto decisions taken from the packings of completed batches."""

    def __init__(self, cases: list[Case], store: CheckpointStore):
        self.cases, self.store = cases, store
        self.fresh: dict[tuple[int, int], tuple[dict, dict]] = {}
        self.timings: list[parallel.RankTiming] = []
        self.decisions: dict[int, AutoDecision] = {}
        self._stacks: dict[int, _Stacks] = {}
        self.missing = 0

    def after(self, outcome, todo, plan, costs, progress, say) -> tuple[str, dict[int, int]]:
        """Take a round's outcome; return ("stopped" | "more" | "done", the next plan)."""
        if outcome is not None:
            if outcome.results:
                work = sum(r.work for r in outcome.results.values())
                progress(len(outcome.results), work, sum(costs[t] for t in outcome.results),
                         force=True)
                progress.end_round(work)
            for t, result in outcome.results.items():
                self.fresh[todo[t][0].index, todo[t][1]] = (result.meta, result.arrays)
            if self.timings:
                self.timings = [parallel.RankTiming(busy=a.busy + b.busy, wall=a.wall + b.wall,
                                                    tasks=a.tasks + b.tasks)
                                for a, b in zip(self.timings, outcome.timings, strict=True)]
            else:
                self.timings = list(outcome.timings)
            self.missing = len(todo) - len(outcome.results)
            if self.missing:
                return "stopped", plan
        plan = dict(plan)
        for case in self.cases:
            if case.auto is None or case.index in self.decisions:
                continue
            n = plan[case.index]
            stacks = self._stacks.setdefault(case.index, _Stacks((*BAND_ARRAYS, "bed_top")))
            for r in range(stacks.seen, n):
                meta, arrays = self._packing(case.index, r, stacks.names)
                stacks.seen += 1
                if not meta.get("failed"):  # a failure (on_failure: record) is in no figure
                    stacks.append(arrays)
            rows = stacks.view()
            figure = (target_figure(case, {k: rows[k] for k in BAND_ARRAYS}, rows["bed_top"])
                      if stacks.n else math.inf)
            decision, plan[case.index] = decide(case, n, figure)
            if decision.final:
                del self._stacks[case.index]
            what = f"standard error {figure:.3g} ({case.auto.quantity}) with {n} packings"
            if decision.final:
                self.decisions[case.index] = decision
                verdict = ("target reached" if decision.reached else
                           f"target {case.auto.target_se:g} NOT reached at max")
                say(f"packbed.sweep: case {case.index}: {what}: {verdict}")
            else:
                say(f"packbed.sweep: case {case.index}: {what} > {case.auto.target_se:g}: "
                    f"{plan[case.index] - n} more")
        more = any(c.auto is not None and c.index not in self.decisions for c in self.cases)
        return ("more" if more else "done"), plan

    def _packing(self, case: int, replica: int, names) -> tuple[dict, dict]:
        """A packing's (meta, arrays): this run's, or (computed by an earlier run) the store's."""
        if (case, replica) in self.fresh:
            return self.fresh[case, replica]
        return self.store.load(case, replica, names)


class _Stacks:
    """Named per-packing arrays stacked in replica order, grown a packing at a time with room
    doubled when full: each decision of a replicas: auto case reads packings 0..n-1 without
    stacking them all again (at 2000 packings of 1001 points that took 0.2 s a decision)."""

    def __init__(self, names: tuple[str, ...]):
        self.names, self.n = names, 0
        self.seen = 0  # packings looked at, failed ones included
        self._arrays: dict[str, np.ndarray] = {}

    def append(self, row: dict) -> None:
        for name in self.names:
            value = np.asarray(row[name])
            held = self._arrays.get(name)
            if held is None or held.shape[0] == self.n:
                grown = np.empty((max(8, 2 * self.n), *value.shape), dtype=value.dtype)
                if held is not None:
                    grown[:self.n] = held[:self.n]
                self._arrays[name] = held = grown
            held[self.n] = value
        self.n += 1

    def view(self) -> dict[str, np.ndarray]:
        """Packings 0..n-1 of each array (views, valid until the next append)."""
        return {name: a[:self.n] for name, a in self._arrays.items()}


def _finish(cfg, cases, args, argv, ctx, store, rounds, plan, status, wall, stop) -> int:
    """On rank 0 after the tasks: write the results file, or say how to resume."""
    total = sum(plan.values())
    if status == "stopped":
        more = " so far" if any(c.auto for c in cases) else ""
        removed = stop.remove_honoured_file()
        cause = "a signal" if removed is None else f"its stop file {removed} (now removed)"
        sys.stderr.write(
            f"packbed.sweep: stopped by {cause} with {total - rounds.missing} of {total} "
            f"packings{more} saved in {store.directory}; resume with:\n"
            f"  {_resume_command(ctx, argv)}\n")
        return EXIT_INTERRUPTED
    empty = _write_output(cfg, cases, args, argv, ctx, store, rounds, plan, wall)
    store.remove()
    if not args.quiet:
        _print_summary(args.output, cases, rounds, wall)
    for case, first in empty:
        sys.stderr.write(f"packbed.sweep: error: {case_name(case)}: all {plan[case.index]} "
                         f"packings failed, so it has no figure (its failures are in "
                         f"{args.output}); the first: {first}\n")
    return EXIT_FAILED if empty else EXIT_OK


def _write_output(cfg, cases, args, argv, ctx, store, rounds, plan, wall) -> list:
    """Assemble every case's rows (this run's from the gathers, earlier ones from the store):
    packings 0..plan[c]-1 of each case c. Returns (case, first error) of each case whose
    packings all failed (written with its failures only)."""
    manifest = store.read_manifest()
    empty = []

    def rows(case: Case) -> list:
        names = result_names(case)
        return [rounds.fresh.get((case.index, r)) or store.load(case.index, r, names)
                for r in range(plan[case.index])]

    def assembled(case: Case) -> CaseData:
        data = case_data(cfg, case, rows(case), store, rounds.decisions.get(case.index))
        if not data.attrs["n_analysed"]:
            empty.append((case, data.failures["error"][0]))
        return data

    data = (assembled(case) for case in cases)
    timings = rounds.timings or [parallel.RankTiming(0.0, 0.0, 0)] * ctx.size
    write_results(
        args.output,
        config_text=cfg.text,
        root_attrs={"base_seed": cfg.base_seed, "on_failure": cfg.on_failure,
                    "n_cases": len(cases),
                    "n_packings": sum(plan.values()),
                    "save_particles": cfg.output.save_particles,
                    "config_fingerprint": config_fingerprint(cfg)},
        run_attrs={"created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   "command": shlex.join(["python", "-m", "packbed.sweep", *argv]),
                   "n_ranks": ctx.size, "slurm_job_id": _slurm_job_id(),
                   "config_source": cfg.source, "wall_seconds": wall,
                   "n_sessions": len(manifest["sessions"]),
                   "n_packings_this_session": len(rounds.fresh)},
        run_datasets={"rank_busy_seconds": [t.busy for t in timings],
                      "rank_wall_seconds": [t.wall for t in timings],
                      "rank_idle_seconds": [t.idle for t in timings],
                      "rank_packings": [t.tasks for t in timings]},
        cases=data,
        overwrite=args.overwrite,
        length_unit=cfg.length_unit,
    )
    return empty


def adhesion_lines(case: Case) -> list[str]:
    """The derived adhesion of a hamaker case, for --dry-run and the summary, with a warning
    where F/(m g) > 1 caps K at 1 (such spheres stick at their first contact), and a note where
    a K_wall between 0 and 1 acts as 0."""
    derived = derived_adhesion(case)
    if derived is None:
        return []
    radii, k, ratio = (derived[n] for n in ("adhesion_radii", "adhesion_K",
                                             "adhesion_force_ratio"))
    pairs = "; ".join(f"r = {radii[i]:.4g} on {radii[j]:.4g}: {k[i, j]:.4g}"
                      for i in range(radii.size) for j in range(radii.size))
    walls = ", ".join(f"{w:.4g}" for w in derived["adhesion_K_wall"])
    lines = [f"    derived adhesion (hamaker): K (moving on support) {pairs}; K_wall {walls}"]
    k_wall = derived["adhesion_K_wall"]
    weak = (k_wall > 0.0) & (k_wall < 1.0)
    if np.any(weak):
        which = ", ".join(f"{r:.4g}" for r in radii[weak])
        lines.append(f"    K_wall < 1 has no effect (r = {which}): those spheres do not stick to "
                     f"the walls, as with K_wall = 0; {WALL_K_REASON}")
    capped = ratio > 1.0
    if np.any(capped) or np.any(derived["adhesion_wall_force_ratio"] > 1.0):
        worst = max(float(ratio.max()), float(derived["adhesion_wall_force_ratio"].max()))
        lines.append(f"    WARNING: F/(m g) up to {worst:.4g} > 1 caps K at 1: those spheres "
                     "stick at their first contact (a ballistic bed); check length_scale and "
                     "the Hamaker constant")
    return lines


def mean_se(data: Mapping, group: str, name: str) -> tuple:
    """(mean, standard error) of a summarised quantity (packbed.quantities) of a case group of
    a results file (read_results' dictionary or open_results' reader)."""
    mean, se, _ = summary_names(name)
    return data[f"{group}/{mean}"], data[f"{group}/{se}"]


def _first_error(data: Mapping, group: str) -> str:
    """The error of a case's first failed packing."""
    errors = data[f"{group}/failures/error"]
    return errors if isinstance(errors, str) else str(errors[0])


def summary_lines(data: Mapping, cases: list[Case]) -> list[str]:
    """What the summary says of each case: its porosity with its error bar (not called bulk
    where there is no steady range), the window and the rule that chose it, and a warning for a
    drift with height or a segregating mixture."""
    lines = []
    unit = data["/@attrs"]["length_unit"]
    for case in cases:
        g = f"/case_{case.index:03d}"
        attrs = data[f"{g}@attrs"]
        if attrs["window_rule"] == WINDOW_NO_PACKING:
            lines.append(f"  {case_name(case)}: WARNING: all {attrs['n_failed']} packings "
                         f"failed: no figure; seeds, errors and last positions in {g}/failures. "
                         f"The first: {_first_error(data, g)}")
            continue
        mean, se = mean_se(data, g, "bulk_porosity")
        n_rep = int(attrs["n_analysed"])
        spread = (f"+/- {float(se):.4f} over {n_rep} packings" if n_rep > 1
                  else "from one packing (no standard error)")
        z0, z1 = data[f"{g}/window"][0, 2]
        not_bulk = (attrs["window_rule"] == "no steady range"
                    or bool(attrs.get("loose_top_warning", False)))
        what = "porosity of the window (not a bulk value)" if not_bulk else "bulk porosity"
        lines.append(f"  {case_name(case)}: {what} {float(mean):.4f} {spread}, z = {fmt_z(z0)} to "
                     f"{fmt_z(z1)} {unit}")
        lines.append(f"    window: {attrs['window_note']}")
        top = float(np.max(data[f"{g}/bed_top"]))
        if z0 >= top:
            lines.append(f"    WARNING: the window lies above the bed (its highest top is at z = "
                         f"{fmt_z(top)}): the porosity {float(mean):.4f} is that of empty space, "
                         "not of the bed; the bed is shallower than the floor margin")
        if attrs["n_failed"]:
            failed = data[f"{g}/failures/replica"]
            shown = ", ".join(str(r) for r in failed[:10]) + (", ..." if failed.size > 10 else "")
            lines.append(f"    WARNING: {attrs['n_failed']} of {attrs['replicas']} packings failed "
                         f"(replicas {shown}) and are left out of every figure; seeds, errors and "
                         f"last positions in {g}/failures. The first: {_first_error(data, g)}")
        if attrs.get("replicas_rule") == "auto":
            which = {"bulk": "the bulk porosity", "profile": "every point of the x profile",
                     "both": "the bulk porosity and every point of the x profile"}
            verdict = ("reached" if attrs["target_reached"] else
                       f"NOT reached: the most packings allowed (max {attrs['replicas_max']}) "
                       "were built")
            lines.append(f"    replicas: auto, target standard error {attrs['target_se']:g} "
                         f"of {which[attrs['target_quantity']]}: {verdict}, with {n_rep} "
                         f"packings (standard error {attrs['target_figure']:.3g})")
        lines.extend(adhesion_lines(case))
        if attrs["drift_warning"]:
            change, change_se = mean_se(data, g, "porosity_drift")
            lines.append(f"    WARNING: the porosity drifts with height by "
                         f"{_signed_pm(change, change_se)} across the window, more "
                         "than its standard error: see the height profile (plot --height)")
        if f"{g}/{summary_names('class_fraction')[0]}" in data:
            fractions, fse = mean_se(data, g, "class_fraction")
            poured = getattr(case.params.sizes, "fractions", None)  # None: log-normal
            text = "    solids in the window by size class: " + ", ".join(
                f"{f:.3f} +/- {e:.3f}" for f, e in zip(fractions, fse, strict=True))
            if poured:
                text += f" (poured: {', '.join(f'{p:g}' for p in poured)}"
                if np.any(significant(fractions - np.asarray(poured), fse, n_rep)):
                    text += "; the window holds another mixture than was poured"
                text += ")"
            lines.append(text)
        if attrs.get("segregation_warning"):
            fractions = mean_se(data, g, "class_fraction")[0]
            change, change_se = mean_se(data, g, "composition_drift")
            parts = ", ".join(f"class {j} {f:.3f} ({_signed_pm(c, e)})"
                              for j, (f, c, e) in enumerate(zip(fractions, change, change_se,
                                                                strict=True)))
            lines.append("    WARNING: segregating: the volume fractions of the size classes "
                         f"change with height across the window ({parts}): its porosity "
                         "describes no one material (plot --height --by-class)")
    return lines


def _signed_pm(value, se) -> str:
    """A signed change +/- its standard error, with digits enough for the error's first two
    significant figures (at least three decimals): a small significant change never reads as
    "-0.000 +/- 0.000"."""
    value, se = float(value), float(se)
    decimals = 3 if not se > 0.0 or se >= 0.01 else 1 - math.floor(math.log10(se))
    return f"{value:+.{decimals}f} +/- {se:.{decimals}f}"


def _print_summary(output: Path, cases: list[Case], rounds: _Rounds, wall: float) -> None:
    with open_results(output) as data:
        _print_summary_of(data, output, cases, rounds, wall)


def _print_summary_of(data: Mapping, output: Path, cases: list[Case], rounds: _Rounds,
                      wall: float) -> None:
    print(f"wrote {output} in {_hms(wall)}")
    total = int(data["/@attrs"]["n_packings"])
    compute = sum(float(np.sum(data[f"/case_{c.index:03d}/timing/{name}"]))
                  for c in cases for name in ("build_seconds", "analysis_seconds"))
    sessions = int(data["/run@attrs"]["n_sessions"])
    failed = sum(int(data[f"/case_{c.index:03d}@attrs"]["n_failed"]) for c in cases)
    if failed:
        print(f"  WARNING: {failed} of {total} packings failed (on_failure: record): left out of "
              "the statistics, listed per case below")
    print(f"  {total} packings in all, {len(rounds.fresh)} computed by this run"
          f"{f' (run {sessions} of {sessions})' if sessions > 1 else ''}; compute time of all "
          f"of them {_hms(compute)} (build and analysis, summed over ranks and runs)")
    for line in summary_lines(data, cases):
        print(line)
    for rank, t in enumerate(rounds.timings):
        print(f"  rank {rank}: {t.tasks} packings, busy {t.busy:.1f} s, idle {t.idle:.1f} s")


def main(argv: list[str] | None = None) -> int:
    """Entry point; every exception on any rank ends the whole job with a message."""
    argv = sys.argv[1:] if argv is None else list(argv)
    # The stop handlers first: a signal while MPI starts or rank 0 scans the store is kept.
    with StopSignals() as stop:
        ctx = parallel.start()
        try:
            return _run(ctx, argv, stop)
        except SystemExit:
            raise
        except BrokenPipeError:  # output piped into e.g. head: not an error of the sweep
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return EXIT_FAILED
        except KeyboardInterrupt as exc:
            return _stop_at_once(ctx, argv, str(exc) or "interrupted (SIGINT)")
        except TaskError as exc:
            # An engine failure is one line with what to report; anything else gets its traceback.
            cause = None if exc.recordable or _caused_by(exc, MemoryError) else exc
            ctx.abort(f"packbed.sweep: error: {exc}", cause)
            return EXIT_FAILED
        except SweepError as exc:  # found while assembling: the checkpoints are kept
            ctx.abort(f"packbed.sweep: error: {exc}")
            return EXIT_FAILED
        except BaseException as exc:
            first_line = (str(exc).splitlines() or [type(exc).__name__])[0]
            ctx.abort(f"packbed.sweep: error: {first_line}", exc)
            return EXIT_FAILED


def _stop_at_once(ctx: parallel.Context, argv: list[str], message: str) -> int:
    """Ctrl-C or a second stop signal: one message from rank 0, status 130 from the job.

    Every rank gets the signal (mpiexec and srun pass it on), each at a different point of its
    work, so there is no collective to end on: rank 0 prints and leaves without MPI_Finalize,
    which makes the launcher end the other ranks (srun needs --kill-on-bad-exit, which
    jobs/sweep.sbatch gives); the other ranks leave silently a moment later if still alive.
    """
    for s in (*StopSignals.SIGNALS, signal.SIGINT):
        signal.signal(s, signal.SIG_IGN)  # the launcher's own TERM to the ranks comes next
    if ctx.is_root:
        sys.stderr.write(f"packbed.sweep: {message}; finished packings are kept: resume with "
                         f"{_resume_command(ctx, argv)}\n")
        sys.stderr.flush()
    if ctx.comm is None:
        return EXIT_SIGINT
    if not ctx.is_root:
        time.sleep(2.0)
    sys.stdout.flush()
    os._exit(EXIT_SIGINT)


if __name__ == "__main__":
    sys.exit(main())
