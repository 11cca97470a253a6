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
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from packbed import __version__, parallel
from packbed.check import check
from packbed.config import (
    DEFAULT_CONFIG_YAML,
    Case,
    ConfigError,
    LogNormalSizesConfig,
    SweepConfig,
    case_parameters,
    config_fingerprint,
    expand_cases,
    load_config,
)
from packbed.io import (
    CHECKPOINT_SCHEMA_VERSION,
    PARTICLE_ARRAYS,
    CaseData,
    CheckpointStore,
    read_results,
    write_results,
)
from packbed.packing import WALL_K_REASON, DepositionError, build_packing, report_hint
from packbed.profiles import (
    AXES,
    DEFAULT_MARGIN_DIAMETERS,
    SIDE_WALLS,
    Window,
    bed_top,
    contact_pairs,
    coordination_numbers,
    fold,
    porosity_profile,
)
from packbed.stats import summarize
from packbed.steady import (
    band_edges,
    band_figures,
    core_porosity_bands,
    drift,
    fmt_z,
    significant,
    steady_range,
    wall_zone_porosity_bands,
    window_profile,
    window_sum,
)

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_SIGINT = 130
EXIT_INTERRUPTED = 75  # EX_TEMPFAIL: stopped by a signal, resumable (the SLURM scripts requeue)

# For the --dry-run estimate only: spheres per second per rank, build + check + profile, measured
# end to end on one core of the development machine (monodisperse, K = 0).
NOMINAL_SPHERES_PER_SECOND = 70_000.0
# Packing fraction of sequential deposition at K = 0 and K = 1 (docs: anchors), for estimates.
_PHI_K0, _PHI_K1 = 0.58, 0.15
_BYTES_PER_SPHERE = 8 * 3 + 8 + 2 + 1 + 4 * 3  # centers, radii, size_class, status, supports
DEFAULT_OUTPUT_NAME = "packbed-default.h5"


class SweepError(Exception):
    """A problem that stops the sweep before it computes (output exists, foreign checkpoint)."""


class TaskError(RuntimeError):
    """A packing failed; the message names the case, the replica and the seed."""


class Interrupted(KeyboardInterrupt):
    """A second stop signal: drop the packings in hand and end the job at once."""


# ---------------------------------------------------------------------------------------------
# One packing: build, check, analyse


def seed_entropy(cfg: SweepConfig, case: Case, replica: int) -> list[int]:
    """The SeedSequence entropy of packing (case, replica): [base_seed, case index, replica]."""
    return [cfg.base_seed, case.index, replica]


def n_classes(case: Case) -> int:
    """Number of size classes the engine reports in size_class for this case."""
    if isinstance(case.params.sizes, LogNormalSizesConfig):
        return len(case.packing_spec().sizes.class_edges()) - 1
    return len(case.params.sizes.radii)


def estimate_spheres(case: Case) -> int:
    """Rough number of spheres of one packing of the case (for ordering tasks and estimates)."""
    spec = case.packing_spec()
    adhesion = spec.adhesion
    if hasattr(adhesion, "k"):
        k = adhesion.k
    else:
        k = adhesion.coefficient(spec.sizes.max_radius, spec.sizes.max_radius)
    phi = _PHI_K0 + (_PHI_K1 - _PHI_K0) * k
    volume = phi * spec.box.lx * spec.box.ly * spec.box.height
    if spec.max_solid_volume is not None:
        volume = min(volume, spec.max_solid_volume)
    n = volume / spec.sizes.mean_sphere_volume()
    if spec.max_spheres is not None:
        n = min(n, spec.max_spheres)
    return max(1, round(n))


def _margin(case: Case) -> float:
    """The floor and side-wall margin: DEFAULT_MARGIN_DIAMETERS largest diameters."""
    return DEFAULT_MARGIN_DIAMETERS * 2.0 * case.packing_spec().sizes.max_radius


def _rectangles(case: Case) -> tuple[tuple[tuple[float, float], ...], ...]:
    """(rect, core): the window's x-y rectangle (the margin clear of the side walls, or the
    config's y range) and the bulk core inside it (rect, at least the margin from the walls)."""
    p, m = case.params, _margin(case)
    x = (m, p.container.lx - m)
    y = p.analysis.window.y if p.analysis.window.y is not None else (m, p.container.ly - m)
    core = (x, (max(y[0], m), min(y[1], p.container.ly - m)))
    return (x, tuple(map(float, y))), core


def band_edges_of(case: Case) -> np.ndarray:
    """The case's height bands, about one largest diameter each: from the floor margin to the
    container height, or spanning the config's analysis.window.z exactly."""
    p, m = case.params, _margin(case)
    z = p.analysis.window.z if p.analysis.window.z is not None else (m, p.container.height)
    return band_edges(z[0], z[1], m / DEFAULT_MARGIN_DIAMETERS)


# The arrays analyse() returns for each packing: saved in the checkpoint store, gathered, and
# turned into the results file's figures by measure() once the case's window is known.
RESULT_ARRAYS = ("porosity_bands", "solid_volume_bands", "coordination_bands",
                 "wall_contacts_bands", "porosity_z", "bed_top", "stuck_fraction",
                 "rested_fraction", "n_spheres", "n_by_class", "n_bottom", "n_stuck",
                 "n_rested", "solid_volume")
# ... and, for mixtures, the solid fraction of each size class along z.
CLASS_ARRAYS = ("solid_fraction_z_by_class",)
BAND_ARRAYS = RESULT_ARRAYS[:4]


def result_names(case: Case) -> tuple[str, ...]:
    """The names of the arrays analyse() returns for a packing of this case."""
    return RESULT_ARRAYS + (CLASS_ARRAYS if n_classes(case) > 1 else ())


# Per-packing figures whose mean, standard error and count the results file also holds.
SUMMARIZED = ("porosity", "porosity_z", "bulk_porosity", "bulk_porosity_bands",
              "porosity_drift", "mean_coordination", "wall_contact_density", "stuck_fraction",
              "rested_fraction", "solid_fraction_z_by_class", "class_fraction",
              "composition_drift")


def analyse(case: Case, packing, pairs=None) -> dict[str, np.ndarray]:
    """Per-packing results (RESULT_ARRAYS, and CLASS_ARRAYS for mixtures): the figures of each
    height band (x profile, core solid volume by class, coordination, wall contacts), the
    height profile, bed top, stuck and rested fractions, counts."""
    p = case.params
    c, r = packing.centers, packing.radii
    box = (p.container.lx, p.container.ly, p.container.height)
    rect, core = _rectangles(case)
    bin_width = p.analysis.bin_width
    if p.analysis.kind == "slab" and bin_width is None:
        bin_width = p.container.lx / (p.analysis.n_points - 1)
    classes = n_classes(case)
    bands = band_figures(c, r, box, band_edges_of(case), rect, core, case.positions(),
                         kind=p.analysis.kind, bin_width=bin_width,
                         size_class=packing.size_class, n_classes=classes,
                         coordination=coordination_numbers(c, r, box, pairs=pairs))
    # The height profile over the window's x-y rectangle, floor to top included.
    column = Window(x0=rect[0][0], x1=rect[0][1], y0=rect[1][0], y1=rect[1][1])
    height_profile = porosity_profile(c, r, box, case.heights(), axis="z", window=column)
    counts = packing.status_counts()
    by_class = np.bincount(packing.size_class, minlength=classes).astype(np.int64)
    out = {
        **bands,
        "porosity_z": height_profile,
        "bed_top": np.float64(bed_top(c, r)),
        "stuck_fraction": np.float64(counts["stuck"] / packing.n_spheres),
        "rested_fraction": np.float64(counts["rested"] / packing.n_spheres),
        "n_spheres": np.int64(packing.n_spheres),
        "n_by_class": by_class,
        **{f"n_{name}": np.int64(value) for name, value in counts.items()},
        "solid_volume": np.float64(packing.solid_volume),
    }
    if classes > 1:
        solid = np.zeros((classes, height_profile.size))
        for j in range(classes):
            mine = packing.size_class == j
            if np.any(mine):
                solid[j] = 1.0 - porosity_profile(c[mine], r[mine], box, case.heights(),
                                                  axis="z", window=column)
        out["solid_fraction_z_by_class"] = solid
    return out


@dataclasses.dataclass(frozen=True)
class Measurement:
    """A case's window and what it gives: per-packing figures (the results file's datasets)
    and the verdicts (case attributes) the summary reports."""

    per_packing: dict[str, np.ndarray]
    attrs: dict[str, object]


def measure(case: Case, bands: dict[str, np.ndarray], tops: np.ndarray) -> Measurement:
    """The case's measuring window from all its packings' band figures (stacked in replica
    order), and the window's figures for every packing: x profile, bulk porosity and its drift
    with height, coordination, wall contacts, class composition and its drift.

    The z range is the config's analysis.window.z, or else the steady range of the ensemble
    (steady_range on the core porosity and the porosity within one largest diameter of the x
    walls, where the first minimum lies); see
    docs/profiles.md. Depends only on the packings, not on how they were computed."""
    p, m = case.params, _margin(case)
    edges = band_edges_of(case)
    rect, core = _rectangles(case)
    porosity_bands = core_porosity_bands(bands["solid_volume_bands"], edges, core)
    loose_top = False
    if p.analysis.window.z is not None:
        rule, k0, k1 = "given", 0, edges.size - 1
        note = (f"window z = {fmt_z(edges[0])} to {fmt_z(edges[-1])} from the config "
                "(analysis.window.z)")
        # Above the candidates of the steady range (within the margin of the mean bed top) a
        # given window takes in the loose top, or lies above the bed: not a bulk.
        mean_top = float(np.mean(tops))
        if edges[-1] > mean_top - m:
            loose_top = True
            where = ("lies above the bed" if edges[0] >= mean_top else
                     f"reaches above z = {fmt_z(mean_top - m)}, into the loose top")
            note += (f"; WARNING: it {where} (mean bed top {mean_top:.4g}; a bulk window ends "
                     f"at least {m:.4g}, {DEFAULT_MARGIN_DIAMETERS:g} largest diameters, below "
                     "it): not a bulk value")
    else:
        near_wall = wall_zone_porosity_bands(bands["porosity_bands"], case.positions(),
                                             p.container.lx, m / DEFAULT_MARGIN_DIAMETERS)
        found = steady_range(edges, [porosity_bands, near_wall], tops, m,
                             names=("core porosity", "near-wall porosity"))
        rule = "steady" if found.steady else "no steady range"
        k0, k1, note = found.k0, found.k1, found.reason
    z0, z1 = float(edges[k0]), float(edges[k1])
    height = z1 - z0
    solid = window_sum(bands["solid_volume_bands"], k0, k1)
    core_volume = (core[0][1] - core[0][0]) * (core[1][1] - core[1][0]) * height
    coordination = window_sum(bands["coordination_bands"], k0, k1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_coord = coordination[:, 0] / coordination[:, 1]
    faces = np.array([rect[1 - AXES.index(name[0])] for name in SIDE_WALLS])
    face_area = (faces[:, 1] - faces[:, 0]) * height
    n_rep = tops.size
    bounds = np.array([[*rect[0]], [*rect[1]], [z0, z1]])
    out = {
        "porosity": window_profile(bands["porosity_bands"], edges, k0, k1),
        "bulk_porosity": 1.0 - solid.sum(axis=1) / core_volume,
        "bulk_porosity_bands": porosity_bands,
        "porosity_drift": drift(porosity_bands, edges, k0, k1),
        "mean_coordination": mean_coord,
        "wall_contact_density": window_sum(bands["wall_contacts_bands"], k0, k1) / face_area,
        "window": np.broadcast_to(bounds, (n_rep, 3, 2)).copy(),
    }
    bulk_se = summarize(out["bulk_porosity"]).sem
    drifting = summarize(out["porosity_drift"])
    attrs = {"window_rule": rule, "window_note": note, "loose_top_warning": loose_top,
             "drift_warning": bool(significant(drifting.mean, drifting.sem, n_rep, bulk_se))}
    classes = bands["solid_volume_bands"].shape[2]
    if classes > 1:
        band_solid = bands["solid_volume_bands"]
        with np.errstate(invalid="ignore", divide="ignore"):
            composition = band_solid / band_solid.sum(axis=2, keepdims=True)
            out["class_fraction"] = solid / solid.sum(axis=1, keepdims=True)
        out["composition_drift"] = drift(composition, edges, k0, k1)
        changing = summarize(out["composition_drift"])
        attrs["segregation_warning"] = bool(np.any(significant(changing.mean, changing.sem, n_rep)))
    return Measurement(per_packing=out, attrs=attrs)


def build_and_analyse(cfg: SweepConfig, case: Case, replica: int, poll=None):
    """Build packing (case, replica) from its own seed, check it, analyse it.

    Returns (packing, arrays, meta); raises TaskError naming the task if anything fails,
    including a packing that does not pass check().
    """
    entropy = seed_entropy(cfg, case, replica)
    where = f"case {case.index} ({case.label}) replica {replica} (seed {entropy})"
    try:
        rng = np.random.default_rng(np.random.SeedSequence(entropy))
        progress = None if poll is None else (lambda n, seconds: poll())
        packing = build_packing(case.packing_spec(), rng, progress=progress)
        started = time.perf_counter()
        # One contact search serves check() (overlaps) and the coordination numbers.
        pairs = contact_pairs(packing.centers, packing.radii)
        report = check(packing, pairs=pairs)
        if not report.ok:
            raise TaskError("the packing failed check(): " + "; ".join(report.problems))
        arrays = analyse(case, packing, pairs)
        analysis_seconds = time.perf_counter() - started
    except KeyboardInterrupt:
        raise
    except DepositionError as exc:
        raise TaskError(f"{where}: {exc}. {report_hint()}") from exc
    except Exception as exc:
        raise TaskError(f"{where}: {type(exc).__name__}: {exc}") from exc
    meta = {"case": case.index, "replica": replica, "stop_reason": packing.stop_reason,
            "build_seconds": packing.seconds, "analysis_seconds": analysis_seconds}
    return packing, arrays, meta


# ---------------------------------------------------------------------------------------------
# Assembling the results file on rank 0


def _stack(rows: list[dict], name: str) -> np.ndarray:
    return np.stack([np.asarray(row[name]) for row in rows])


def case_data(cfg: SweepConfig, case: Case, rows: list[tuple[dict, dict]], store):
    """The io.CaseData of one case from its (meta, arrays) rows in replica order."""
    metas = [m for m, _ in rows]
    arrays = [a for _, a in rows]
    x = case.positions()
    names = result_names(case)
    stacked = {name: _stack(arrays, name) for name in names}
    measured = measure(case, {n: stacked.pop(n) for n in BAND_ARRAYS}, stacked["bed_top"])
    per_packing = {**measured.per_packing, **stacked}
    case_datasets = derived_adhesion(case) or {}
    per_packing["seed_entropy"] = np.array(
        [seed_entropy(cfg, case, r) for r in range(case.replicas)], dtype=np.int64)
    per_packing["stop_reason"] = np.array([m["stop_reason"] for m in metas])
    summaries = {}
    for name in SUMMARIZED:
        if name in per_packing:
            s = summarize(per_packing[name])
            summaries[name] = (s.mean, s.sem, s.n)
    distance = None
    if case.params.analysis.fold:
        folded = fold(x, per_packing["porosity"], case.params.container.lx)
        distance = folded.distance
        per_packing["porosity_folded"] = folded.values
        s = summarize(folded.values)
        summaries["porosity_folded"] = (s.mean, s.sem, s.n)
    timing = {
        "build_seconds": np.array([m["build_seconds"] for m in metas]),
        "analysis_seconds": np.array([m["analysis_seconds"] for m in metas]),
        "rank": np.array([m["rank"] for m in metas], dtype=np.int64),
        "session": np.array([m["session"] for m in metas], dtype=np.int64),
    }
    spec = case.packing_spec()
    particles = None
    if cfg.output.save_particles:
        def particles(replica: int, index: int = case.index):
            return store.load(index, replica, PARTICLE_ARRAYS)[1]
    return CaseData(
        index=case.index, label=case.label, parameters=case_parameters(case), x=x,
        z=case.heights(),
        per_packing=per_packing, summaries=summaries, timing=timing, distance=distance,
        particles=particles,
        bands=band_edges_of(case), datasets=case_datasets,
        attrs={"replicas": case.replicas, "diameter": 2.0 * spec.sizes.max_radius,
               "swept": ", ".join(p for p, _ in case.swept), **measured.attrs},
    )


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
                        help="print the cases and tasks with size estimates; compute nothing")
    parser.add_argument("--print-config", action="store_true",
                        help="print the built-in default config (YAML with comments) and exit")
    parser.add_argument("--stop-file", type=Path, metavar="PATH",
                        help="stop as on SIGUSR1 once PATH exists (rank 0 checks about once a "
                             "second); jobs/sweep.sbatch uses OUTPUT.stop")
    loud = parser.add_mutually_exclusive_group()
    loud.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    loud.add_argument("-v", "--verbose", action="store_true",
                      help="also print a line per finished packing (from each rank)")
    return parser


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = round(seconds)
    return f"{seconds // 3600:d}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class Progress:
    """Progress lines on rank 0: packings done / total, spheres per second, elapsed, ETA."""

    def __init__(self, total: int, prior: int, total_cost: int, *, enabled: bool,
                 interval: float):
        self.total, self.prior, self.total_cost = total, prior, total_cost
        self.enabled, self.interval = enabled, interval
        self.start = time.perf_counter()
        self.last = -math.inf
        self.shown = -1
        self.first: tuple[float, int] | None = None  # (time, cost done) at the first line

    def __call__(self, done: int, work: int, cost: int, *, force: bool = False) -> None:
        now = time.perf_counter()
        if not self.enabled or done == 0:
            return
        # A line per interval while packings finish, a heartbeat every 10 intervals otherwise.
        wait = self.interval if done != self.shown else 10.0 * self.interval
        if now - self.last < wait and not force:
            return
        self.last, self.shown = now, done
        elapsed = now - self.start
        rate = work / elapsed if elapsed > 0 else 0.0
        # The remaining time from the pace since the first line, not since the start: the first
        # packings include compiling the kernels (some 20 s on a fresh machine).
        eta = "--"
        if self.first is None:
            self.first = (now, cost)
        elif cost > self.first[1]:
            pace = (now - self.first[0]) / (cost - self.first[1])
            eta = _hms(pace * (self.total_cost - cost))
        finished = self.prior + done
        sys.stderr.write(f"[{finished}/{self.total}] {100.0 * finished / self.total:5.1f}%  "
                         f"{rate:,.0f} spheres/s  elapsed {_hms(elapsed)}  ETA {eta}\n")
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


def _print_dry_run(cfg: SweepConfig, cases: list[Case], ctx: parallel.Context,
                   verbose: bool) -> None:
    estimates = [estimate_spheres(c) for c in cases]
    n_packings = sum(c.replicas for c in cases)
    spheres = sum(c.replicas * e for c, e in zip(cases, estimates, strict=True))
    profile_bytes = sum(c.replicas * c.params.analysis.n_points * 8 * 1.5 for c in cases)
    print(f"{cfg.source}: {len(cases)} case(s), {n_packings} packings, about {spheres:,} "
          f"spheres in all (estimated)")
    print(f"{'case':>4}  {'replicas':>8}  {'spheres/packing':>15}  label")
    for c, e in zip(cases, estimates, strict=True):
        print(f"{c.index:>4}  {c.replicas:>8}  {e:>15,}  {c.label}")
        for line in adhesion_lines(c):
            print(line)
    core_seconds = spheres / NOMINAL_SPHERES_PER_SECOND
    longest = max(estimates) / NOMINAL_SPHERES_PER_SECOND
    wall = max(core_seconds / ctx.size, longest)
    print(f"time: about {_hms(core_seconds)} of compute at a nominal "
          f"{NOMINAL_SPHERES_PER_SECOND:,.0f} spheres/s per rank, so about {_hms(wall)} "
          f"on {ctx.size} rank(s) (the longest packing: {_hms(longest)})")
    size = f"results file: about {profile_bytes / 1e6:,.1f} MB"
    if cfg.output.save_particles:
        size += f" plus {spheres * _BYTES_PER_SPHERE / 1e6:,.0f} MB of particles"
    print(size)
    order = sorted(((e, c.index, c) for c, e in zip(cases, estimates, strict=True)),
                   key=lambda t: (-t[0], t[1]))
    print("tasks in hand-out order (largest first):")
    for _, _, c in order:
        if verbose:
            for r in range(c.replicas):
                print(f"  case {c.index} replica {r}  seed {seed_entropy(cfg, c, r)}")
        else:
            print(f"  case {c.index} replicas 0..{c.replicas - 1}  seeds "
                  f"[{cfg.base_seed}, {c.index}, 0..{c.replicas - 1}]")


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


def _same_results(out: Path, fingerprint: str) -> bool:
    try:
        return read_results(out).get("/@attrs", {}).get("config_fingerprint") == fingerprint
    except OSError:  # not a results file
        return False


def _prepare_store(args, cfg: SweepConfig, fingerprint: str, ctx: parallel.Context,
                   n_tasks: int) -> _Prepared:
    """On rank 0: check the output, then open (--resume) or create the checkpoint store."""
    out = args.output
    store = CheckpointStore.for_output(out)
    if out.exists() and not args.overwrite:
        if args.resume and not store.exists() and _same_results(out, fingerprint):
            return _Prepared(notes=[f"{out} is complete: nothing to do"], complete=True)
        raise SweepError(f"{out} exists: use --overwrite to replace it, or another -o")
    session_info = {"started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                    "n_ranks": ctx.size, "slurm_job_id": _slurm_job_id()}
    if store.exists() and args.resume:
        try:
            manifest = store.read_manifest()
        except (OSError, ValueError) as exc:
            raise SweepError(f"{store.directory}: unreadable manifest ({exc}): use "
                             "--overwrite to discard it and start afresh") from None
        if manifest.get("config_fingerprint") != fingerprint:
            raise SweepError(f"{store.directory} holds checkpoints of a different config: "
                             "use --overwrite to discard them and start afresh")
        if manifest.get("schema_version") != CHECKPOINT_SCHEMA_VERSION:
            raise SweepError(f"{store.directory} is a checkpoint store of format "
                             f"{manifest.get('schema_version')}, this packbed writes "
                             f"{CHECKPOINT_SCHEMA_VERSION}: use --overwrite to discard it and "
                             "start afresh")
        if manifest.get("packbed_version") != __version__:
            raise SweepError(f"{store.directory} was written by packbed "
                             f"{manifest.get('packbed_version')}, this is {__version__}: "
                             "use --overwrite to discard it and start afresh")
        notes = [f"{store.directory}/{tail} (computed again)" for tail in store.torn_tails()]
        manifest["sessions"].append(session_info)
        store.write_manifest(manifest)
        done = store.keys()
        notes.append(f"resuming: {len(done)} of {n_tasks} packings found in {store.directory}")
        return _Prepared(session=len(manifest["sessions"]) - 1, done=done, notes=notes)
    if store.exists():
        if not args.overwrite:
            raise SweepError(f"{store.directory} holds an unfinished run: add --resume to "
                             "continue it, or --overwrite to discard it and start afresh")
        store.remove()
    store.create({"packbed_version": __version__, "config_fingerprint": fingerprint,
                  "config_source": cfg.source, "n_packings": n_tasks,
                  "sessions": [session_info]})
    return _Prepared(notes=["nothing to resume: starting afresh"] if args.resume else [])


def _run(ctx: parallel.Context, argv: list[str], stop: StopSignals) -> int:
    args = build_parser(ctx.rank).parse_args(argv)
    stop.configure(ctx.rank, args.quiet, args.stop_file)
    say = (lambda *a: print(*a, file=sys.stderr, flush=True)) if (
        ctx.is_root and not args.quiet) else (lambda *a: None)
    if args.print_config:
        if ctx.is_root:
            sys.stdout.write(DEFAULT_CONFIG_YAML)
        return EXIT_OK

    # Every rank validates the config before the first collective call.
    error = None
    try:
        cfg = load_config(args.config)
        cases = expand_cases(cfg)
    except ConfigError as exc:
        error = str(exc)
    errors = ctx.gather(error)
    if not ctx.all_true(error is None):
        if ctx.is_root:
            rank, message = next((k, e) for k, e in enumerate(errors) if e is not None)
            where = f" (on rank {rank})" if rank else ""
            sys.stderr.write(f"packbed.sweep: error{where}: {message}\n")
        return EXIT_USAGE
    if args.dry_run:
        if ctx.is_root:
            _print_dry_run(cfg, cases, ctx, args.verbose)
        return EXIT_OK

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

    done_set = set(map(tuple, prepared.done))
    todo = [(case, r) for case, r in tasks if (case.index, r) not in done_set]
    costs = [estimate_spheres(case) for case, _ in todo]
    say(f"packbed.sweep: {len(cases)} case(s), {len(tasks)} packings, {len(todo)} to compute "
        f"on {ctx.size} rank(s); output {args.output}")
    progress = Progress(len(tasks), len(done_set), sum(costs), enabled=not args.quiet,
                        interval=1.0 if sys.stderr.isatty() else 10.0)
    save_particles = cfg.output.save_particles

    def compute(task: int, poll) -> parallel.TaskResult:
        case, replica = todo[task]
        packing, arrays, meta = build_and_analyse(cfg, case, replica, poll)
        meta.update(rank=ctx.rank, session=prepared.session)
        extra = {n: getattr(packing, n) for n in PARTICLE_ARRAYS} if save_particles else {}
        store.save(case.index, replica, meta, {**arrays, **extra})
        if args.verbose:
            sys.stderr.write(f"rank {ctx.rank}: case {case.index} replica {replica}: "
                             f"{packing.n_spheres} spheres in {packing.seconds:.2f} s\n")
        return parallel.TaskResult(meta=meta, arrays=arrays, work=packing.n_spheres)

    started = time.perf_counter()
    outcome = parallel.run_tasks(ctx, costs, compute, stop_requested=stop,
                                 on_progress=progress)
    wall = time.perf_counter() - started
    code = EXIT_OK
    # The handlers stay on while rank 0 writes: a first signal then lets the write finish.
    if ctx.is_root:
        code = _finish(cfg, cases, args, argv, ctx, store, outcome, todo, costs, progress, wall)
    return ctx.bcast_int(code)


def _finish(cfg, cases, args, argv, ctx, store, outcome, todo, costs, progress, wall) -> int:
    """On rank 0 after the tasks: write the results file, or say how to resume."""
    if outcome.results:
        progress(len(outcome.results), sum(r.work for r in outcome.results.values()),
                 sum(costs[t] for t in outcome.results), force=True)
    missing = len(todo) - len(outcome.results)
    total = sum(c.replicas for c in cases)
    if missing:
        sys.stderr.write(
            f"packbed.sweep: stopped by a signal with {total - missing} of {total} packings "
            f"saved in {store.directory}; resume with:\n  {_resume_command(ctx, argv)}\n")
        return EXIT_INTERRUPTED
    _write_output(cfg, cases, args, argv, ctx, store, outcome, todo, wall)
    store.remove()
    if not args.quiet:
        _print_summary(args.output, cases, outcome, wall)
    return EXIT_OK


def _write_output(cfg, cases, args, argv, ctx, store, outcome, todo, wall) -> None:
    """Assemble every case's rows (this run's from the gather, earlier ones from the store)."""
    fresh = {(todo[t][0].index, todo[t][1]): (r.meta, r.arrays)
             for t, r in outcome.results.items()}
    manifest = store.read_manifest()

    def rows(case: Case) -> list:
        names = result_names(case)
        return [fresh.get((case.index, r)) or store.load(case.index, r, names)
                for r in range(case.replicas)]

    data = (case_data(cfg, case, rows(case), store) for case in cases)
    timings = outcome.timings
    write_results(
        args.output,
        config_text=cfg.text,
        root_attrs={"base_seed": cfg.base_seed, "n_cases": len(cases),
                    "n_packings": sum(c.replicas for c in cases),
                    "save_particles": cfg.output.save_particles,
                    "config_fingerprint": config_fingerprint(cfg)},
        run_attrs={"created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   "command": shlex.join(["python", "-m", "packbed.sweep", *argv]),
                   "n_ranks": ctx.size, "slurm_job_id": _slurm_job_id(),
                   "config_source": cfg.source, "wall_seconds": wall,
                   "n_sessions": len(manifest["sessions"]),
                   "n_packings_this_session": len(outcome.results)},
        run_datasets={"rank_busy_seconds": [t.busy for t in timings],
                      "rank_wall_seconds": [t.wall for t in timings],
                      "rank_idle_seconds": [t.idle for t in timings],
                      "rank_packings": [t.tasks for t in timings]},
        cases=data,
        overwrite=args.overwrite,
    )


def derived_adhesion(case: Case) -> dict[str, np.ndarray] | None:
    """For a hamaker adhesion block: the radii it is evaluated at (each discrete size, or the
    edges of the log-normal radius bins), the force ratio F/(m g) and the coefficient
    K = min(1, F/(m g)) for each (moving, support) pair, and K_wall for each radius (0 without
    wall adhesion). None for a constant K, which the parameters give already."""
    adhesion = case.packing_spec().adhesion
    if not hasattr(adhesion, "beta"):
        return None
    sizes = case.packing_spec().sizes
    radii = np.asarray(sizes.radii if hasattr(sizes, "radii") else sizes.class_edges(),
                       dtype=np.float64)
    moving, support = radii[:, None], radii[None, :]
    ratio = adhesion.beta * (2.0 * moving * support / (moving + support)) / moving**3
    wall_ratio = adhesion.beta * 2.0 * radii / radii**3 if adhesion.wall else np.zeros_like(radii)
    return {"adhesion_radii": radii, "adhesion_force_ratio": ratio,
            "adhesion_K": np.minimum(1.0, ratio), "adhesion_wall_force_ratio": wall_ratio,
            "adhesion_K_wall": np.minimum(1.0, wall_ratio)}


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


def summary_lines(data: dict, cases: list[Case]) -> list[str]:
    """What the summary says of each case: its porosity with its error bar (not called bulk
    where there is no steady range), the window and the rule that chose it, and a warning for a
    drift with height or a segregating mixture."""
    lines = []
    for case in cases:
        g = f"/case_{case.index:03d}"
        attrs = data[f"{g}@attrs"]
        mean, se = data[f"{g}/bulk_porosity_mean"], data[f"{g}/bulk_porosity_se"]
        spread = (f"+/- {float(se):.4f} over {case.replicas} packings" if case.replicas > 1
                  else "from one packing (no standard error)")
        z0, z1 = data[f"{g}/window"][0, 2]
        not_bulk = (attrs["window_rule"] == "no steady range"
                    or bool(attrs.get("loose_top_warning", False)))
        what = "porosity of the window (not a bulk value)" if not_bulk else "bulk porosity"
        name = f"case {case.index}"
        if case.label != name:
            name += f" ({case.label})"
        lines.append(f"  {name}: {what} {float(mean):.4f} {spread}, z = {fmt_z(z0)} to "
                     f"{fmt_z(z1)}")
        lines.append(f"    window: {attrs['window_note']}")
        lines.extend(adhesion_lines(case))
        if attrs["drift_warning"]:
            lines.append(f"    WARNING: the porosity drifts with height by "
                         f"{float(data[f'{g}/porosity_drift_mean']):+.4f} +/- "
                         f"{float(data[f'{g}/porosity_drift_se']):.4f} across the window, more "
                         "than its standard error: see the height profile (plot --height)")
        if f"{g}/class_fraction_mean" in data:
            fractions, fse = data[f"{g}/class_fraction_mean"], data[f"{g}/class_fraction_se"]
            poured = getattr(case.params.sizes, "fractions", None)  # None: log-normal
            text = "    solids in the window by size class: " + ", ".join(
                f"{f:.3f} +/- {e:.3f}" for f, e in zip(fractions, fse, strict=True))
            if poured:
                text += f" (poured: {', '.join(f'{p:g}' for p in poured)}"
                if np.any(significant(fractions - np.asarray(poured), fse, case.replicas)):
                    text += "; the window holds another mixture than was poured"
                text += ")"
            lines.append(text)
        if attrs.get("segregation_warning"):
            fractions = data[f"{g}/class_fraction_mean"]
            change = data[f"{g}/composition_drift_mean"]
            change_se = data[f"{g}/composition_drift_se"]
            parts = ", ".join(f"class {j} {f:.3f} ({c:+.3f} +/- {e:.3f})"
                              for j, (f, c, e) in enumerate(zip(fractions, change, change_se,
                                                                strict=True)))
            lines.append("    WARNING: segregating: the volume fractions of the size classes "
                         f"change with height across the window ({parts}): its porosity "
                         "describes no one material (plot --height --by-class)")
    return lines


def _print_summary(output: Path, cases: list[Case], outcome, wall: float) -> None:
    data = read_results(output)
    print(f"wrote {output} in {_hms(wall)}")
    total = sum(c.replicas for c in cases)
    compute = sum(float(np.sum(data[f"/case_{c.index:03d}/timing/{name}"]))
                  for c in cases for name in ("build_seconds", "analysis_seconds"))
    sessions = int(data["/run@attrs"]["n_sessions"])
    print(f"  {total} packings in all, {len(outcome.results)} computed by this run"
          f"{f' (run {sessions} of {sessions})' if sessions > 1 else ''}; compute time of all "
          f"of them {_hms(compute)} (build and analysis, summed over ranks and runs)")
    for line in summary_lines(data, cases):
        print(line)
    for rank, t in enumerate(outcome.timings):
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
            cause = None if isinstance(exc.__cause__, DepositionError) else exc
            ctx.abort(f"packbed.sweep: error: {exc}", cause)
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
