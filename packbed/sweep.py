"""The sweep's command line: many packings per case over MPI ranks, one HDF5 results file.

    mpiexec -n N python -m packbed.sweep [CONFIG.yaml] [-o OUT.h5] [--resume] [--overwrite]
                                         [--dry-run] [--print-config] [--quiet] [--verbose]
                                         [--stop-file PATH]

This module is what the user meets: the arguments, the messages and exit codes, the stop
signals and the stop file, the progress lines, the dry run's report and the summary. What a
run does (seeds, building and analysing each packing, the checkpoint store and --resume, the
rounds of tasks, the results file) is packbed.campaign's; how many packings a replicas: auto
case gets is packbed.replicas'.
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
from pathlib import Path

import numpy as np

from packbed import campaign, parallel
from packbed import packing as engine
from packbed.analysis import (
    WINDOW_NO_PACKING,
    assembly_bytes,
    derived_adhesion,
    estimate_spheres,
    packing_memory,
    shallow_bed,
)
from packbed.config import (
    DEFAULT_CONFIG_YAML,
    Case,
    ConfigError,
    SweepConfig,
    expand_cases,
    load_config,
)
from packbed.io import CheckpointStore, open_results
from packbed.packing import WALL_K_REASON, format_bytes
from packbed.quantities import summary_names
from packbed.replicas import needed_replicas
from packbed.steady import fmt_z, significant

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_SIGINT = 130
EXIT_INTERRUPTED = 75  # EX_TEMPFAIL: stopped by a signal, resumable (the SLURM scripts requeue)
_BYTES_PER_SPHERE = 8 * 3 + 8 + 2 + 1 + 4 * 3  # centers, radii, size_class, status, supports
DEFAULT_OUTPUT_NAME = "packbed-default.h5"


class Interrupted(KeyboardInterrupt):
    """A second stop signal: drop the packings in hand and end the job at once."""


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


# ---------------------------------------------------------------------------------------------
# --dry-run's report


def _print_dry_run(cfg: SweepConfig, cases: list[Case], measured: campaign.PilotTimes,
                   ranks: int, verbose: bool) -> str | None:
    """Print the dry run's report for ranks ranks from what the pilots measured; return the
    memory refusal the run would meet (None: none)."""
    pilots, imports, warm, timed_on = (measured.pilots, measured.imports, measured.warm,
                                       measured.ranks)
    estimates = [estimate_spheres(c) for c in cases]
    counts = [c.replicas if p.replicas is None else p.replicas
              for c, p in zip(cases, pilots, strict=True)]
    n_packings = sum(counts)
    spheres = sum(n * e for n, e in zip(counts, estimates, strict=True))
    profile_bytes = sum(n * (c.wall_distances().size if c.tube else c.params.analysis.n_points)
                        * 8 * 1.5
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
    problem = campaign.memory_problem(cases, assembles=True)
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
                print(f"  case {c.index} replica {r}  seed {campaign.seed_entropy(cfg, c, r)}")
        else:
            print(f"  case {c.index} replicas 0..{n - 1}  seeds "
                  f"[{cfg.base_seed}, {c.index}, 0..{n - 1}]")
    return problem


# ---------------------------------------------------------------------------------------------
# The run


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
        error = campaign.memory_problem(cases, assembles=ctx.is_root)
    errors = ctx.gather(error)
    if not ctx.all_true(error is None):
        if ctx.is_root:
            rank, message = next((k, e) for k, e in enumerate(errors) if e is not None)
            where = f" (on rank {rank})" if rank else ""
            sys.stderr.write(f"packbed.sweep: error{where}: {message}\n")
        return EXIT_USAGE
    if args.dry_run:
        # Every rank times its pilots at once, as the ranks of the run will share the machine.
        measured = campaign.time_pilots(ctx, cfg, cases)
        refused = None
        if ctx.is_root:
            refused = _print_dry_run(cfg, cases, measured, args.ranks or ctx.size, args.verbose)
        return ctx.bcast_int(EXIT_USAGE if refused else EXIT_OK)

    args.output = args.output or _default_output(args.config)
    prepared = None
    if ctx.is_root:
        try:
            prepared = campaign.prepare_store(args.output, cfg, cases, resume=args.resume,
                                              overwrite=args.overwrite, n_ranks=ctx.size)
        except (campaign.SweepError, OSError) as exc:
            prepared = campaign.Prepared(problem=str(exc))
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

    # The kernels are loaded (on a machine's first run: compiled, minutes) before the tasks, so
    # that no rank's busy time, rate or first packing carries them.
    say("packbed.sweep: loading the compiled kernels (a first run on a machine compiles them: "
        "a few minutes)")
    loaded = campaign.load_kernels(cases)
    ctx.all_true(True)
    say(f"packbed.sweep: kernels ready in {_span(loaded)}")
    progress = Progress(enabled=not args.quiet, interval=1.0 if sys.stderr.isatty() else 10.0,
                        auto_max=(sum(c.replicas for c in cases)
                                  if any(c.auto for c in cases) else None))
    end = campaign.run_rounds(ctx, cfg, cases, store, prepared, args.output, stop=stop,
                              progress=progress, say=say,
                              tell=lambda line: sys.stderr.write(line + "\n"),
                              verbose=args.verbose)
    code = EXIT_OK
    # The handlers stay on while rank 0 writes: a first signal then lets the write finish.
    if ctx.is_root:
        code = _finish(cfg, cases, args, argv, ctx, store, end, stop)
    return ctx.bcast_int(code)


def _finish(cfg: SweepConfig, cases: list[Case], args, argv: list[str], ctx: parallel.Context,
            store: CheckpointStore, end: campaign.RunEnd, stop: StopSignals) -> int:
    """On rank 0 after the tasks: write the results file, or say how to resume."""
    plan, rounds = end.plan, end.rounds
    total = sum(plan.values())
    if end.status == "stopped":
        more = " so far" if any(c.auto for c in cases) else ""
        removed = stop.remove_honoured_file()
        cause = "a signal" if removed is None else f"its stop file {removed} (now removed)"
        sys.stderr.write(
            f"packbed.sweep: stopped by {cause} with {total - rounds.missing} of {total} "
            f"packings{more} saved in {store.directory}; resume with:\n"
            f"  {_resume_command(ctx, argv)}\n")
        return EXIT_INTERRUPTED
    empty = campaign.write_output(args.output, cfg, cases, end, store, n_ranks=ctx.size,
                                  command=shlex.join(["python", "-m", "packbed.sweep", *argv]),
                                  overwrite=args.overwrite)
    store.remove()
    if not args.quiet:
        _print_summary(args.output, cases, rounds, end.seconds)
    for case, first in empty:
        sys.stderr.write(f"packbed.sweep: error: {campaign.case_name(case)}: all "
                         f"{plan[case.index]} packings failed, so it has no figure (its failures "
                         f"are in {args.output}); the first: {first}\n")
    return EXIT_FAILED if empty else EXIT_OK


# ---------------------------------------------------------------------------------------------
# The summary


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
            lines.append(f"  {campaign.case_name(case)}: WARNING: all {attrs['n_failed']} packings "
                         f"failed: no figure; seeds, errors and last positions in {g}/failures. "
                         f"The first: {_first_error(data, g)}")
            continue
        # A tube's figure is the porosity of its window's whole cross-section (wall layers in).
        mean, se = mean_se(data, g, "window_porosity" if case.tube else "bulk_porosity")
        n_rep = int(attrs["n_analysed"])
        spread = (f"+/- {float(se):.4f} over {n_rep} packings" if n_rep > 1
                  else "from one packing (no standard error)")
        z0, z1 = attrs["window_z"] if case.tube else data[f"{g}/window"][0, 2]
        not_bulk = (attrs["window_rule"] == "no steady range"
                    or bool(attrs.get("loose_top_warning", False)))
        what = "porosity of the window (not a bulk value)" if not_bulk else "bulk porosity"
        if case.tube:
            what = ("mean porosity of the tube's window" + (" (not a bulk value)"
                                                           if not_bulk else ""))
        lines.append(f"  {campaign.case_name(case)}: {what} {float(mean):.4f} {spread}, "
                     f"z = {fmt_z(z0)} to {fmt_z(z1)} {unit}")
        lines.append(f"    window: {attrs['window_note']}")
        top = float(np.max(data[f"{g}/bed_top"]))
        if z0 >= top:
            why = ("the window given starts above it" if attrs["window_rule"] == "given"
                   else "the bed is shallower than the floor margin")
            lines.append(f"    WARNING: the window lies above the bed (its highest top is at z = "
                         f"{fmt_z(top)}): the porosity {float(mean):.4f} is that of empty space, "
                         f"not of the bed; {why}")
        if attrs["n_failed"]:
            failed = data[f"{g}/failures/replica"]
            shown = ", ".join(str(r) for r in failed[:10]) + (", ..." if failed.size > 10 else "")
            lines.append(f"    WARNING: {attrs['n_failed']} of {attrs['replicas']} packings failed "
                         f"(replicas {shown}) and are left out of every figure; seeds, errors and "
                         f"last positions in {g}/failures. The first: {_first_error(data, g)}")
        if attrs.get("replicas_rule") == "auto":
            bulk, profile = (("the window porosity", "the radial profile (but the innermost d)")
                             if case.tube else ("the bulk porosity", "the x profile"))
            which = {"bulk": bulk, "profile": f"every point of {profile}",
                     "both": f"{bulk} and every point of {profile}"}
            verdict = ("reached" if attrs["target_reached"] else
                       f"NOT reached: the most packings allowed (max {attrs['replicas_max']}) "
                       "were built")
            lines.append(f"    replicas: auto, target standard error {attrs['target_se']:g} "
                         f"of {which[attrs['target_quantity']]}: {verdict}, with {n_rep} "
                         f"packings (standard error {attrs['target_figure']:.3g})")
        lines.extend(adhesion_lines(case))
        if attrs.get("drift_warning"):  # (a tube's window has no drift check yet)
            change, change_se = mean_se(data, g, "porosity_drift")
            lines.append(f"    WARNING: the porosity drifts with height by "
                         f"{_signed_pm(change, change_se)} across the window, more "
                         "than its standard error: see the height profile (plot --height)")
        if f"{g}/{summary_names('class_fraction')[0]}" in data:
            fractions, fse = mean_se(data, g, "class_fraction")
            poured = getattr(case.params.sizes, "fractions", None)  # None: log-normal
            text = "    solids in the window by size class: " + ", ".join(
                f"{f:.3f} +/- {e:.3f}" for f, e in zip(fractions, fse, strict=True))
            if getattr(case.params.sizes, "stages", None) is not None:
                # Fed in stages: how much of each stage went in is the bed's, not the config's.
                text += f" (fed in stages {list(case.params.sizes.stages)})"
            elif poured:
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


def _print_summary(output: Path, cases: list[Case], rounds: campaign.Rounds, wall: float) -> None:
    with open_results(output) as data:
        _print_summary_of(data, output, cases, rounds, wall)


def _print_summary_of(data: Mapping, output: Path, cases: list[Case], rounds: campaign.Rounds,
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
        except campaign.TaskError as exc:
            # An engine failure is one line with what to report; anything else gets its traceback.
            cause = None if exc.recordable or campaign.caused_by(exc, MemoryError) else exc
            ctx.abort(f"packbed.sweep: error: {exc}", cause)
            return EXIT_FAILED
        except campaign.SweepError as exc:  # found while assembling: the checkpoints are kept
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
