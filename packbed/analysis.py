"""The analysis of packings: what a sweep computes of each packing and of a case's ensemble.

analyse() reduces one packing to the arrays a checkpoint saves (the "packing" quantities of
packbed.quantities); measure() chooses the case's window from all its packings and gives the
window's figures ("window"); ensemble() adds the folded profiles and the summaries, and
derived_adhesion() the case-wide adhesion arrays ("case"). What each quantity is, its unit and
axes are registered in packbed.quantities; none of this knows about MPI, files or the command
line. The figure a replicas: auto case is decided on is measure()'s, in packbed.replicas.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from packbed import packing as engine
from packbed.config import Case, LogNormalSizesConfig
from packbed.container import BOX_WALLS
from packbed.packing import RESTED, STATUS_NAMES, STUCK
from packbed.profiles import (
    AXES,
    DEFAULT_MARGIN_DIAMETERS,
    Window,
    axis_order,
    bed_top,
    coordination_numbers,
    fold,
    porosity_profile,
    subset_order,
    wall_contacts,
)
from packbed.quantities import of_stage, summarized
from packbed.radial import height_porosity, radial_profile, shell_porosity
from packbed.stats import summarize
from packbed.steady import (
    MIN_CANDIDATE_BANDS,
    band_edges,
    band_figures,
    core_porosity_bands,
    drift,
    fmt_z,
    significant,
    steady_height,
    steady_range,
    wall_zone_porosity_bands,
    window_profile,
    window_sum,
)

# Of the arrays analyse() returns for each packing (saved in the checkpoint store; which, by
# case: result_names), the band figures measure() makes the case's window and its figures from:
# the checkpoints hold them, the results file does not.
BAND_ARRAYS = tuple(q.name for q in of_stage("packing") if not q.in_results)


# The window rule of a case whose packings all failed (on_failure: record): no window, no figure.
WINDOW_NO_PACKING = "no packing"


def n_classes(case: Case) -> int:
    """Number of size classes the engine reports in size_class for this case."""
    if isinstance(case.params.sizes, LogNormalSizesConfig):
        return len(case.packing_spec().sizes.class_edges()) - 1
    return len(case.params.sizes.radii)


def estimate_spheres(case: Case) -> int:
    """Rough number of spheres of one packing of the case (packbed.packing.estimate_spheres)."""
    return engine.estimate_spheres(case.packing_spec())


def margin(case: Case) -> float:
    """The floor and side-wall margin: DEFAULT_MARGIN_DIAMETERS largest diameters."""
    return DEFAULT_MARGIN_DIAMETERS * 2.0 * case.packing_spec().sizes.max_radius


def _rectangles(case: Case) -> tuple[tuple[tuple[float, float], ...], ...]:
    """(rect, core): the window's x-y rectangle (the margin clear of the side walls, or the
    config's y range) and the bulk core inside it (rect, at least the margin from the walls)."""
    p, m = case.params, margin(case)
    x = (m, p.box.lx - m)
    y = p.analysis.window.y if p.analysis.window.y is not None else (m, p.box.ly - m)
    core = (x, (max(y[0], m), min(y[1], p.box.ly - m)))
    return (x, tuple(map(float, y))), core


def band_edges_of(case: Case) -> np.ndarray:
    """The case's height bands, about one largest diameter each: from the floor margin to the
    container height, or spanning the config's analysis.window.z exactly."""
    p, m = case.params, margin(case)
    if case.tube:  # no bands: the window is given before the packings are analysed
        return np.array(case.tube_window())
    z = p.analysis.window.z if p.analysis.window.z is not None else (m, p.box.height)
    return band_edges(z[0], z[1], m / DEFAULT_MARGIN_DIAMETERS)


def shallow_bed(case: Case) -> str | None:
    """Why the case's bed is expected to be too shallow for a steady range (one clause), or None:
    with no analysis.window.z the window needs MIN_CANDIDATE_BANDS bands between the floor
    margin and the margin below the bed top (steady.steady_height of a bed with no floor layers
    or loose top)."""
    m = margin(case)
    top = engine.estimated_bed_height(case.packing_spec())
    if case.tube:
        z1 = case.tube_window()[1]
        if top >= z1 + m:
            return None
        return (f"its bed is expected to be about {top:.3g} high, below the window's top "
                f"{z1:.3g} plus the margin {m:.3g}, so its window takes in the loose top: more "
                "spheres (max_spheres, max_solid_volume), or a lower analysis.radial.z")
    if case.params.analysis.window.z is not None:
        return None
    need = steady_height(0.0, 0.0, m, m / DEFAULT_MARGIN_DIAMETERS)
    if top >= need:
        return None
    return (f"its bed is expected to be about {top:.3g} high, too shallow for a steady range "
            f"(the window needs a bed top above about {need:.3g}: {MIN_CANDIDATE_BANDS} bands "
            f"of one largest diameter between the floor margin and {m:.3g} below the top), so "
            "its porosity will be no bulk value: more spheres (max_spheres, max_solid_volume), "
            "or analysis.window.z")


def _packing_quantities(case: Case):
    """The registered quantities analyse() computes for a packing of this case (those of
    mixtures for a mixture, those of its motion model), in registry order."""
    return of_stage("packing", mixture=n_classes(case) > 1, motion=case.params.motion,
                    container=case.container)


def result_names(case: Case) -> tuple[str, ...]:
    """The names of the arrays analyse() returns for a packing of this case."""
    return tuple(q.name for q in _packing_quantities(case))


# What analyse() allocates per sphere beside the arrays it returns (the sort order along z,
# band indices and masks, the z-sorted copies of the slab kernel, the coordination numbers),
# with check()'s contacts that it reads: 112 + 8 B traced on a 1.06 M-sphere monodisperse bed
# and on the Fig. 4 binary bed, up to 130 B in the process's peak (scripts/memory_with_check.py,
# docs/performance.md); rounded up.
ANALYSIS_BYTES_PER_SPHERE = 144
# and per height band (edges, band indices, the areas the bands are divided by): 46 B measured
# on 2000 spheres of r = 1e-4 in the unit cube (4,997 bands); rounded up.
ANALYSIS_BYTES_PER_BAND = 64
# Copies of the packings' result arrays rank 0 holds while it assembles a case: the rows read
# from the checkpoint store and their stack (analysis.ensemble).
ASSEMBLY_COPIES = 2


def result_bytes(case: Case) -> int:
    """Bytes of the arrays analyse() returns for one packing of the case, from the registry's
    axes at the case's sizes: what a checkpoint record and rank 0's assembly hold per packing.
    The band x profiles dominate for fine spheres in a tall container (bands times points)."""
    tube = case.tube
    sizes = {"band": band_edges_of(case).size - 1,
             "x": 0 if tube else case.positions().size,
             "wall_distance": case.wall_distances().size if tube else 0,
             "class": n_classes(case), "sum_count": 2, "wall": len(BOX_WALLS),
             "z": case.heights().size}
    names = set(result_names(case))
    return sum(np.dtype(q.dtype).itemsize * math.prod(sizes[axis] for axis in q.axes)
               for q in of_stage("packing") if q.name in names)


def packing_memory(case: Case) -> engine.MemoryEstimate:
    """The memory a sweep's packing of the case holds on its rank: the engine's estimate of the
    build and check(), with the analysis's arrays as a further phase beside the packing."""
    estimate = engine.memory_estimate(case.packing_spec())
    bands = band_edges_of(case).size - 1
    analysis = (estimate.spheres * ANALYSIS_BYTES_PER_SPHERE + bands * ANALYSIS_BYTES_PER_BAND
                + result_bytes(case))
    return dataclasses.replace(estimate, analysis_bytes=analysis)


def assembly_bytes(case: Case, packings: int) -> int:
    """The memory rank 0 holds while it assembles a case of this many packings."""
    return ASSEMBLY_COPIES * packings * result_bytes(case)


def analyse(case: Case, packing, contacts=None) -> dict[str, np.ndarray]:
    """Per-packing results (result_names): the figures of each height band (x profile, core
    solid volume by class, coordination, wall contacts), the height profile, bed top, stuck and
    rested fractions, counts, and the engine's counters of its motion model (Packing.counters).
    ``contacts``: check()'s report.contacts, if at hand (else the contacts are searched for)."""
    if case.tube:
        return _analyse_tube(case, packing)
    p = case.params
    c, r = packing.centers, packing.radii
    box = (p.box.lx, p.box.ly, p.box.height)
    rect, core = _rectangles(case)
    bin_width = p.analysis.bin_width
    if p.analysis.kind == "slab" and bin_width is None:
        bin_width = p.box.lx / (p.analysis.n_points - 1)
    classes = n_classes(case)
    z_order = axis_order(c, "z")  # one sort for every profile and band volume along z
    bands = band_figures(c, r, box, band_edges_of(case), rect, core, case.positions(),
                         kind=p.analysis.kind, bin_width=bin_width,
                         size_class=packing.size_class, n_classes=classes,
                         coordination=coordination_numbers(c, r, box,
                                                           sphere_contacts=contacts),
                         z_order=z_order)
    # The height profile over the window's x-y rectangle, floor to top included.
    column = Window(x0=rect[0][0], x1=rect[0][1], y0=rect[1][0], y1=rect[1][1])
    height_profile = porosity_profile(c, r, box, case.heights(), axis="z", window=column,
                                      order=z_order)
    out = {
        **bands,
        "porosity_z": height_profile,
        **_common(case, packing, classes),
    }
    if classes > 1:
        solid = np.zeros((classes, height_profile.size))
        for j in range(classes):
            mine = packing.size_class == j
            if np.any(mine):
                solid[j] = 1.0 - porosity_profile(c[mine], r[mine], box, case.heights(),
                                                  axis="z", window=column,
                                                  order=subset_order(z_order, mine))
        out["solid_fraction_z_by_class"] = solid
    return _with_counters(case, packing, out)


def _analyse_tube(case: Case, packing) -> dict[str, np.ndarray]:
    """analyse() of a packing in a tube: the radial profile against the distance from the wall
    (in largest diameters) and the porosity of the whole cross-section, both in the window
    (Case.tube_window), the height profile over the cross-section, and what every packing has."""
    p = case.params.analysis
    c, r = packing.centers, packing.radii
    tube = packing.spec.box
    where = {"axis": tube.axis, "tube_radius": 0.5 * tube.diameter}
    z = case.tube_window()
    bin_width = None
    if p.kind == "shell":
        bin_width = p.spacing if p.bin_width is None else p.bin_width
    profile = radial_profile(c, r, case.wall_distances(), z=z, kind=p.kind,
                             bin_width_d=bin_width, diameter=case.diameter(), **where)
    classes = n_classes(case)
    heights = case.heights()
    out = {
        "porosity_z": height_porosity(c, r, heights, **where),
        "porosity_radial": profile.porosity,
        "window_porosity": np.float64(
            shell_porosity(c, r, [0.0, where["tube_radius"]], z=z, **where)[0]),
        "core_porosity": np.float64(tube_core_porosity(case, packing)),
        "tube_wall_contact_density": np.float64(tube_wall_contact_density(case, packing)),
        **_common(case, packing, classes),
    }
    if classes > 1:
        solid = np.zeros((classes, heights.size))
        for j in range(classes):
            mine = packing.size_class == j
            if np.any(mine):
                solid[j] = 1.0 - height_porosity(c[mine], r[mine], heights, **where)
        out["solid_fraction_z_by_class"] = solid
    return _with_counters(case, packing, out)


def tube_core_porosity(case: Case, packing) -> float:
    """Porosity of a tube's core in its window: the coaxial cylinder clear of the wall by the
    margin (DEFAULT_MARGIN_DIAMETERS largest diameters, as the box's core is clear of its side
    walls), between the window's z0 and z1 (Case.tube_window); nan if the tube is no wider than
    twice the margin."""
    tube = packing.spec.box
    core = 0.5 * tube.diameter - margin(case)
    if core <= 0.0:
        return math.nan
    return float(shell_porosity(packing.centers, packing.radii, [0.0, core], axis=tube.axis,
                                tube_radius=0.5 * tube.diameter, z=case.tube_window())[0])


def tube_wall_contact_density(case: Case, packing) -> float:
    """Spheres touching a tube's wall (packbed.profiles.wall_contacts' rule and tolerance) with
    their centre in the window, z0 <= z < z1 (Case.tube_window), per area of the wall there,
    pi D (z1 - z0)."""
    tube = packing.spec.box
    z0, z1 = case.tube_window()
    c = packing.centers
    touching = wall_contacts(c, packing.radii, tube)[tube.walls[0].name]
    counted = touching & (c[:, 2] >= z0) & (c[:, 2] < z1)
    return float(np.count_nonzero(counted) / (math.pi * tube.diameter * (z1 - z0)))


def _common(case: Case, packing, classes: int) -> dict[str, np.ndarray]:
    """What analyse() gives of a packing in any container: bed top, fractions and counts."""
    c, r = packing.centers, packing.radii
    counts = packing.status_counts()
    by_class = np.bincount(packing.size_class, minlength=classes).astype(np.int64)
    return {
        "bed_top": np.float64(bed_top(c, r)),
        "stuck_fraction": np.float64(counts[STATUS_NAMES[STUCK]] / packing.n_spheres),
        "rested_fraction": np.float64(counts[STATUS_NAMES[RESTED]] / packing.n_spheres),
        "n_spheres": np.int64(packing.n_spheres),
        "n_by_class": by_class,
        **{f"n_{name}": np.int64(value) for name, value in counts.items()},
        "solid_volume": np.float64(packing.solid_volume),
    }


def _with_counters(case: Case, packing, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """out with the engine's counters of the case's motion model, in registry order."""
    for q in _packing_quantities(case):
        if q.counter:
            out[q.name] = np.int64(packing.counters[q.counter])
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
    p, m = case.params, margin(case)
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
                                             p.box.lx, m / DEFAULT_MARGIN_DIAMETERS)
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
    faces = np.array([rect[1 - AXES.index(wall.axis)] for wall in BOX_WALLS])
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


def tube_window_attrs(case: Case, tops: np.ndarray) -> dict[str, object]:
    """The verdicts of a tube's window (Case.tube_window) on its packings' bed tops: the rule that
    gave it, a note, and whether it takes in the loose top (within the margin of the mean bed
    top: not a bulk value); window_z is the window itself."""
    z0, z1 = case.tube_window()
    m = margin(case)
    given = case.params.analysis.z is not None
    note = (f"window z = {fmt_z(z0)} to {fmt_z(z1)}, the tube's whole cross-section, "
            + ("from the config (analysis.radial.z)" if given else
               f"{DEFAULT_MARGIN_DIAMETERS:g} largest diameters ({m:.4g}) above the floor to "
               f"twice that below box.tube.height"))
    mean_top = float(np.mean(tops))
    loose_top = z1 > mean_top - m
    if loose_top:
        where = ("lies above the bed" if z0 >= mean_top else
                 f"reaches above z = {fmt_z(mean_top - m)}, into the loose top")
        note += (f"; WARNING: it {where} (mean bed top {mean_top:.4g}; a bulk window ends at "
                 f"least {m:.4g} below it): not a bulk value")
    return {"window_rule": "given" if given else "default", "window_note": note,
            "loose_top_warning": loose_top, "window_z": [z0, z1]}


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
    ratio = np.array([[adhesion.force_ratio(r, r2) for r2 in radii] for r in radii])
    wall_ratio = np.array([adhesion.force_ratio(r, None) for r in radii])
    return {"adhesion_radii": radii, "adhesion_force_ratio": ratio,
            "adhesion_K": np.minimum(1.0, ratio), "adhesion_wall_force_ratio": wall_ratio,
            "adhesion_K_wall": np.minimum(1.0, wall_ratio)}


def stack(rows: list[dict], name: str) -> np.ndarray:
    """One array of every packing's rows, stacked in their order (replica order)."""
    return np.stack([np.asarray(row[name]) for row in rows])


@dataclasses.dataclass(frozen=True)
class Ensemble:
    """A case's results from its packings: the per-packing datasets of the "packing",
    "window" and "fold" stages, the summaries (name -> mean, standard error, count), the
    distance scale of the folded profiles (None without fold) and the window's verdicts."""

    per_packing: dict[str, np.ndarray]
    summaries: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    distance: np.ndarray | None
    attrs: dict[str, object]


def ensemble(case: Case, rows: list[dict[str, np.ndarray]]) -> Ensemble:
    """Everything the results file holds of a case that its packings' analyse() arrays give
    (rows in replica order, failed packings left out): the window's figures, the other arrays
    stacked, the profiles folded over the x walls, and the summary of each summarised one."""
    stacked = {name: stack(rows, name) for name in result_names(case)}
    if case.tube:
        measured = Measurement(per_packing={}, attrs=tube_window_attrs(case, stacked["bed_top"]))
    else:
        measured = measure(case, {n: stacked.pop(n) for n in BAND_ARRAYS}, stacked["bed_top"])
    per_packing = {**measured.per_packing, **stacked}
    distance = None
    if not case.tube and case.params.analysis.fold:
        folded = fold(case.positions(), per_packing["porosity"], case.params.box.lx)
        distance = folded.distance
        per_packing["porosity_folded"] = folded.values
    summaries = {}
    for name in summarized():
        if name in per_packing:
            s = summarize(per_packing[name])
            summaries[name] = (s.mean, s.sem, s.n)
    return Ensemble(per_packing=per_packing, summaries=summaries, distance=distance,
                    attrs=measured.attrs)
