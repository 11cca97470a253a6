"""A sweep's packings over the ranks of a parallel.Context, from the checks before the first to
the results file: everything packbed.sweep does apart from its command line.

- One task: packing (case c, replica r) is built from SeedSequence([base_seed, c, r])
  (seed_entropy) on whichever rank takes it, checked and analysed (build_and_analyse); a
  failure is a TaskError naming the task, which on_failure: record may store (failure_meta).
- Before the run: whether every case fits in memory (memory_problem, on every rank, before any
  collective call), the kernels loaded outside the tasks' timing (load_kernels), and on rank 0
  the output and the checkpoint store OUT.h5.partial/ checked, opened for --resume or created
  (prepare_store, which refuses a store of another config, format, version or set of
  quantities before any compute).
- The run: rounds of tasks over the ranks (run_rounds); a fixed case has all its packings in
  the first round, a replicas: auto case grows batch by batch as packbed.replicas decides from
  its packings 0..n-1. Every finished packing is saved to the store at once.
- The results file: rank 0 assembles each case's packings in (case, replica) order
  (case_data) and writes it (write_output), so the file is the same whatever the number of
  ranks, the order of completion, or interruptions resumed with --resume.
- --dry-run's pilots: packings of each case built and timed on every rank at once
  (time_pilots), with the replicas an auto case is expected to take.

Nothing here parses arguments or prints: what the user is told comes back as return values,
exceptions and notes, or goes through the callables the caller passes (say, tell, progress).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from packbed import __version__, parallel
from packbed import analysis as _analysis
from packbed import packing as engine
from packbed.analysis import (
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
    stack,
)
from packbed.check import check
from packbed.config import (
    Case,
    SweepConfig,
    case_parameters,
    config_fingerprint,
    fingerprinted_parameters,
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
from packbed.packing import DepositionError, build_packing, format_bytes, report_hint
from packbed.quantities import signature_differences
from packbed.replicas import (
    AutoDecision,
    auto_attrs,
    decide,
    expected_replicas,
    initial_replicas,
    target_arrays,
    target_figure,
)

# --dry-run times pilot packings of each case on this machine: packings 0, 1, ... until this
# many seconds have passed (at least one), capped at PILOT_MAX_SPHERES spheres each (a larger
# packing is timed per sphere); a replicas: auto case builds its first `min` packings whole.
PILOT_SECONDS = 0.5
PILOT_MAX_SPHERES = 30_000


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


def caused_by(exc: BaseException | None, kind: type[BaseException]) -> bool:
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
    return caused_by(exc, KeyboardInterrupt)


def _slurm_job_id() -> str:
    if "SLURM_ARRAY_JOB_ID" in os.environ:
        return f"{os.environ['SLURM_ARRAY_JOB_ID']}_{os.environ.get('SLURM_ARRAY_TASK_ID', '')}"
    return os.environ.get("SLURM_JOB_ID", "")


# ---------------------------------------------------------------------------------------------
# One packing: build, check, analyse


def case_name(case: Case) -> str:
    """'case 3', or 'case 3 (its label)' where the label says more."""
    name = f"case {case.index}"
    return name if case.label == name else f"{name} ({case.label})"


def seed_entropy(cfg: SweepConfig, case: Case, replica: int) -> list[int]:
    """The SeedSequence entropy of packing (case, replica): [base_seed, case index, replica]."""
    return [cfg.base_seed, case.index, replica]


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


def failure_meta(case: Case, replica: int, exc: TaskError, seconds: float) -> dict:
    """The checkpoint record of a failed packing (on_failure: record): what failed and where."""
    position = None if exc.position is None else [float(v) for v in exc.position]
    return {"case": case.index, "replica": replica, "failed": True, "error": exc.error,
            "sphere": -1 if exc.sphere is None else int(exc.sphere), "position": position,
            "stop_reason": "failed", "build_seconds": seconds, "analysis_seconds": 0.0}


# ---------------------------------------------------------------------------------------------
# Before the run: memory, kernels, the checkpoint store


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
            if need > available and case.tube:
                return (f"{case_name(case)}: assembling its {case.replicas:,} packings' "
                        f"results needs about {format_bytes(need)} on rank 0 "
                        f"({format_bytes(result_bytes(case))} a packing: the radial profile of "
                        f"{case.wall_distances().size:,} points and the height profile), more "
                        f"than the {format_bytes(available)} of memory available: use fewer "
                        "replicas or a coarser analysis.radial.spacing")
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


@dataclasses.dataclass
class Prepared:
    """What rank 0 found about the output and the checkpoints, shared with every rank: the
    session this run is, the packings (case, replica) done before it, notes for the user,
    whether the output is complete already, and the problem that stops the run (None: none)."""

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


def prepare_store(out: Path, cfg: SweepConfig, cases: list[Case], *, resume: bool,
                  overwrite: bool, n_ranks: int) -> Prepared:
    """On rank 0: check the output, then open (resume) or create the checkpoint store beside
    it. Raises SweepError (or OSError) for an output or a store this run may not use."""
    fingerprint = config_fingerprint(cfg)
    n_tasks = sum(case.replicas for case in cases)
    store = CheckpointStore.for_output(out)
    if out.exists() and not overwrite:
        found = _results_fingerprint(out) if resume and not store.exists() else None
        if found == fingerprint:
            return Prepared(notes=[f"{out} is complete: nothing to do"], complete=True)
        if found is not None:
            raise SweepError(f"{out} is a finished run of another config, and its packings are no "
                             "longer saved (the checkpoints are removed once the results file is "
                             "written): a finished run cannot be extended; --overwrite computes "
                             "every packing again, or write to another -o")
        raise SweepError(f"{out} exists: use --overwrite to replace it, or another -o")
    session_info = {"started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                    "n_ranks": n_ranks, "slurm_job_id": _slurm_job_id()}
    if store.exists() and resume:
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
        upto = "up to " if any(c.auto for c in cases) else ""
        notes.append(f"resuming: {len(done)} of {upto}{n_tasks} packings found in "
                     f"{store.directory}")
        return Prepared(session=len(manifest["sessions"]) - 1, done=done, notes=notes)
    if store.exists():
        if not overwrite:
            raise SweepError(f"{store.directory} holds an unfinished run: add --resume to "
                             "continue it, or --overwrite to discard it and start afresh")
        store.remove()
    store.create({"packbed_version": __version__, "config_fingerprint": fingerprint,
                  "packings": packing_fingerprints(cfg),
                  "parameters": fingerprinted_parameters(cfg),
                  "config_source": cfg.source, "n_packings": n_tasks,
                  "sessions": [session_info]})
    return Prepared(notes=["nothing to resume: starting afresh"] if resume else [])


# ---------------------------------------------------------------------------------------------
# The run: rounds of tasks over the ranks


@dataclasses.dataclass
class RunEnd:
    """How a run's rounds ended, on every rank: status "done" or "stopped" (a stop request;
    the store holds what was finished), the plan (packings 0..plan[c]-1 of case c are the
    case's), the seconds the rounds took, and on rank 0 what they brought (else None)."""

    status: str
    plan: dict[int, int]
    seconds: float
    rounds: Rounds | None


def run_rounds(ctx: parallel.Context, cfg: SweepConfig, cases: list[Case],
               store: CheckpointStore, prepared: Prepared, output: Path, *,
               stop: Callable[[], bool], progress, say: Callable[[str], None],
               tell: Callable[[str], None], verbose: bool) -> RunEnd:
    """Compute every packing the cases are to have and do not have yet, round after round.

    Every rank keeps the same plan: packings 0..plan[c]-1 of case c are to be had. A fixed case
    has all its replicas at once; an auto case grows batch by batch, each batch decided by rank
    0 from the packings 0..n-1 alone once all of them are done, never from timing.

    stop() asks to stop after the packings in hand (parallel.run_tasks). progress: rank 0's
    progress lines (packbed.sweep.Progress: round(total, prior, cost), a call per update,
    end_round(work)). say: rank 0's notes of the run (the first round, each auto decision);
    tell: a line from this rank (a failure recorded under on_failure: record, and with verbose
    a line per packing).
    """
    have = set(map(tuple, prepared.done))
    plan = {c.index: initial_replicas(c) for c in cases}
    by_index = {c.index: c for c in cases}
    save_particles = cfg.output.save_particles
    rounds = Rounds(cases, store) if ctx.is_root else None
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
            tell(f"packbed.sweep: WARNING: rank {ctx.rank}: {exc} (recorded and left out of the "
                 "statistics: on_failure is record)")
            return parallel.TaskResult(meta=meta, arrays={}, work=0)
        meta.update(rank=ctx.rank, session=prepared.session)
        extra = {n: getattr(packing, n) for n in PARTICLE_ARRAYS} if save_particles else {}
        store.save(case.index, replica, meta, {**arrays, **extra})
        if verbose:
            tell(f"rank {ctx.rank}: case {case.index} replica {replica}: "
                 f"{packing.n_spheres} spheres in {packing.seconds:.2f} s")
        return parallel.TaskResult(meta=meta, arrays=arrays, work=packing.n_spheres)

    started = time.perf_counter()
    status, outcome_count = "more", 0
    while status == "more":
        todo = [(by_index[i], r) for i, n in plan.items() for r in range(n) if (i, r) not in have]
        outcome = None
        if todo:
            costs = [estimate_spheres(case) for case, _ in todo]
            scheduled = sum(plan.values())
            if outcome_count == 0:
                say(f"packbed.sweep: {len(cases)} case(s), {scheduled} packings"
                    f"{' to begin with' if any(c.auto for c in cases) else ''}, {len(todo)} "
                    f"to compute on {ctx.size} rank(s); output {output}")
            outcome_count += 1
            progress.round(scheduled, scheduled - len(todo), sum(costs))
            outcome = parallel.run_tasks(ctx, costs, compute, stop_requested=stop,
                                         on_progress=progress)
            have.update((case.index, r) for case, r in todo)
        if ctx.is_root:
            status, plan = rounds.after(outcome, todo, plan, costs if todo else [],
                                        progress if todo else None, say)
        status, plan = ctx.bcast((status, plan))
    return RunEnd(status=status, plan=plan, seconds=time.perf_counter() - started,
                    rounds=rounds)


class Rounds:
    """On rank 0: the packings each round brought (fresh), the ranks' timings summed over the
    rounds, the replicas: auto decisions taken from the packings of completed batches, and the
    packings a stopped round left undone (missing)."""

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
            stacks = self._stacks.setdefault(case.index, _Stacks(target_arrays(case)))
            for r in range(stacks.seen, n):
                meta, arrays = self._packing(case.index, r, stacks.names)
                stacks.seen += 1
                if not meta.get("failed"):  # a failure (on_failure: record) is in no figure
                    stacks.append(arrays)
            rows = stacks.view()
            figure = target_figure(case, rows) if stacks.n else math.inf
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
    tube = case.tube  # its profile is radial, its window given: no x and no bands
    common = {"index": case.index, "label": case.label, "parameters": case_parameters(case),
              "x": None if tube else case.positions(), "z": case.heights(),
              "bands": None if tube else band_edges_of(case),
              "wall_distance": case.wall_distances() if tube else None,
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


def write_output(out: Path, cfg: SweepConfig, cases: list[Case], end: RunEnd,
                 store: CheckpointStore, *, n_ranks: int, command: str,
                 overwrite: bool) -> list:
    """On rank 0: assemble every case's rows (this run's from the gathers, earlier ones from the
    store), packings 0..plan[c]-1 of each case c, and write the results file (command: the
    command line it records). Returns (case, first error) of each case whose packings all
    failed (written with its failures only)."""
    rounds, plan = end.rounds, end.plan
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
    timings = rounds.timings or [parallel.RankTiming(0.0, 0.0, 0)] * n_ranks
    write_results(
        out,
        config_text=cfg.text,
        root_attrs={"base_seed": cfg.base_seed, "on_failure": cfg.on_failure,
                    "n_cases": len(cases),
                    "n_packings": sum(plan.values()),
                    "save_particles": cfg.output.save_particles,
                    "config_fingerprint": config_fingerprint(cfg)},
        run_attrs={"created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   "command": command,
                   "n_ranks": n_ranks, "slurm_job_id": _slurm_job_id(),
                   "config_source": cfg.source, "wall_seconds": end.seconds,
                   "n_sessions": len(manifest["sessions"]),
                   "n_packings_this_session": len(rounds.fresh)},
        run_datasets={"rank_busy_seconds": [t.busy for t in timings],
                      "rank_wall_seconds": [t.wall for t in timings],
                      "rank_idle_seconds": [t.idle for t in timings],
                      "rank_packings": [t.tasks for t in timings]},
        cases=data,
        overwrite=overwrite,
        length_unit=cfg.length_unit,
    )
    return empty


# ---------------------------------------------------------------------------------------------
# --dry-run: pilot packings timed on this machine


@dataclasses.dataclass(frozen=True)
class Pilot:
    """What --dry-run measured of a case: seconds per packing (build, check, analysis) on this
    machine, and for replicas: auto the replicas the target is expected to take."""

    seconds: float
    packings: int
    capped: bool
    figure: float = math.nan  # auto: the target's standard error over the pilot packings
    replicas: int | None = None  # auto: the expected number of packings


def pilot(cfg: SweepConfig, case: Case) -> Pilot:
    """Time pilot packings of the case here (see PILOT_SECONDS); for replicas: auto, its first
    min packings, whose standard error gives the expected replicas."""
    spec_cap = case.params.stopping.max_spheres
    estimate = estimate_spheres(case)
    # (A tube is timed whole: no smaller floor of the same kind is written here yet.)
    capped = estimate > PILOT_MAX_SPHERES and case.auto is None and not case.tube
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
    figure = target_figure(case, {k: stack(rows, k) for k in target_arrays(case)})
    return Pilot(seconds=seconds, packings=len(rows), capped=False, figure=figure,
                 replicas=expected_replicas(case, len(rows), figure))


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


@dataclasses.dataclass(frozen=True)
class PilotTimes:
    """What the ranks of a dry run measured, on rank 0: each case's Pilot (its seconds the mean
    over the ranks), and the slowest rank's start-up: imports, then loading the kernels."""

    pilots: list[Pilot]
    imports: float
    warm: float
    ranks: int


def time_pilots(ctx: parallel.Context, cfg: SweepConfig, cases: list[Case]) -> PilotTimes | None:
    """Every rank times its own pilots at once, so that ranks sharing a node's cores and memory
    are timed as they will run; rank 0 gets the PilotTimes (the other ranks None)."""
    imports = _process_age()
    warm = load_kernels(cases)
    measured = ctx.gather((imports, warm, [pilot(cfg, c) for c in cases]))
    if not ctx.is_root:
        return None
    # Every rank builds the same pilot packings (the same seeds): their times are averaged,
    # and a replicas: auto figure is that of one rank's pilot (rank 0's; all are equal).
    pilots = [dataclasses.replace(
        mine, seconds=float(np.mean([m[2][k].seconds for m in measured])))
        for k, mine in enumerate(measured[0][2])]
    return PilotTimes(pilots=pilots, imports=max(m[0] for m in measured),
                      warm=max(m[1] for m in measured), ranks=ctx.size)
