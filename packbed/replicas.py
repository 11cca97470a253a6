"""How many packings a case gets under `replicas: {auto: ...}`: the one home of that rule.

A case with a fixed number of replicas builds exactly that many. An auto case builds its first
`min` packings, then, whenever packings 0..n-1 are all done, compares target_figure() (the
standard error the results file would report for those n packings) with its target_se, and
decide() either finishes the case (the target reached, or n at max) or asks for the next batch.
The decision depends on the packings alone, never on timing or on the number of ranks, so a
sweep gives the same file on any number of ranks and across resumed runs.

Before a run, --dry-run estimates the count from a pilot of `min` packings: the standard error
falls as 1/sqrt(n), which needed_replicas() and expected_replicas() turn into a number.
auto_attrs() is the rule's record in the results file. None of this knows about MPI, files or
the command line.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from packbed.analysis import BAND_ARRAYS, measure
from packbed.config import Case
from packbed.stats import summarize


def target_arrays(case: Case) -> tuple[str, ...]:
    """The per-packing arrays target_figure() reads: a box's band figures and bed tops (its
    window is chosen from them), a tube's window porosity and radial profile (its window is
    given)."""
    if case.tube:
        return ("window_porosity", "porosity_radial")
    return (*BAND_ARRAYS, "bed_top")


def profile_points(case: Case) -> np.ndarray:
    """Which points of a tube's radial profile its profile target covers: all but those within
    one largest diameter of the axis (within half the radius in a tube narrower than 4 d), where
    the coaxial cylinder's area goes to zero and its porosity's standard error grows without
    bound: a target on every point would be decided there, far from the wall layer."""
    radius_d = case.tube_radius()
    return case.wall_distances() <= radius_d - min(1.0, 0.5 * radius_d)


def target_figure(case: Case, rows: dict[str, np.ndarray]) -> float:
    """The standard error that the case's replicas: auto compares with its target_se, from the
    target_arrays() of packings 0..n-1 (stacked in replica order): that of the bulk porosity (a
    tube's: the porosity of its window, the figure its summary gives), the largest over the
    points of the profile (x; a tube's radial one, profile_points()), or the larger of the two
    (quantity: both). It is what the results file would report for those n packings (nan below
    two)."""
    if case.tube:
        bulk, profile = rows["window_porosity"], rows["porosity_radial"][:, profile_points(case)]
    else:
        measured = measure(case, {k: rows[k] for k in BAND_ARRAYS}, rows["bed_top"]).per_packing
        bulk, profile = measured["bulk_porosity"], measured["porosity"]
    figures = []
    if case.auto.quantity in ("bulk", "both"):
        figures.append(summarize(bulk).sem)
    if case.auto.quantity in ("profile", "both"):
        figures.append(np.max(summarize(profile).sem))  # nan if any point is
    return float(np.max(figures))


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


def initial_replicas(case: Case) -> int:
    """The packings a case is to have before any decision: all of a fixed case, the first
    count an auto case decides at (its min)."""
    return case.replicas if case.auto is None else case.auto.counts()[0]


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


def auto_attrs(case: Case, decision: AutoDecision | None) -> dict[str, object]:
    """The results file's record of a case's replicas: auto (nothing for a fixed number)."""
    if case.auto is None:
        return {"replicas_rule": "fixed"}
    return {"replicas_rule": "auto", "target_se": case.auto.target_se,
            "target_quantity": case.auto.quantity, "target_reached": decision.reached,
            "target_figure": decision.figure, "replicas_min": case.auto.min,
            "replicas_max": case.auto.max, "replicas_batch": case.auto.batch}
