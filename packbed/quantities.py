"""The registry of per-packing quantities: every dataset a sweep computes for a case, once.

Each entry says how the quantity is computed (its stage, below), its unit, what it is, the axes
after the replica axis, whether the results file also holds its mean, standard error and count,
and whether it exists for mixtures only. packbed.analysis computes the stages, packbed.io writes
units, descriptions and dimension scales from here, the checkpoint manifest records the
quantities the store holds (so --resume refuses a store of other ones at start), and
docs/output-format.md carries the table `markdown_table()` makes (a test compares them).

Adding a result: one entry here, its computation in packbed.analysis, and the regenerated table
(python scripts/quantities_table.py --write).
"""

from __future__ import annotations

from dataclasses import dataclass

from packbed.container import CylindricalContainer, RectangularContainer
from packbed.kernels.filling import MOTION_MODELS

# Length unit of packbed geometry: the container's unit (the paper's container size, L = 1).
LENGTH_UNIT = "L"

# How a quantity is computed: the step that produces it.
STAGES = {
    "packing": "analysis.analyse: from one packing and check()'s contacts, on the rank that "
               "built it; saved in the checkpoint store",
    "window": "analysis.measure: from all the case's packings once its window is chosen",
    "fold": "analysis.ensemble: the x profiles folded over the walls x = 0 and x = lx "
            "(analysis.fold: true)",
    "task": "the sweep's record of the packing: its seed and why its filling stopped",
    "case": "analysis.derived_adhesion: one array for the case, from its parameters (hamaker "
            "adhesion only)",
    "timing": "the sweep's record of the packing, run-dependent (the case's timing/ group)",
}

# Datasets whose last axis has a dimension scale of that name in a case's group.
SCALED_AXES = ("x", "distance", "z", "band", "wall", "wall_distance")

# The containers a quantity may be restricted to, by kind: the box's (analysis along x, the
# window's bands) and the tube's (radial profile).
CONTAINERS = (RectangularContainer.kind, CylindricalContainer.kind)

# The datasets a summarised quantity adds: suffix and what it holds.
SUMMARY_SUFFIXES = {"_mean": "mean over the packings",
                    "_se": "standard error of the mean (ddof=1)",
                    "_n": "number of packings with a finite value"}


@dataclass(frozen=True)
class Quantity:
    """One quantity: stage (a key of STAGES), unit (in L), description, the axes after the
    replica axis (of the array itself for a case-wide one), numpy dtype code, and whether it is
    summarised, for mixtures only, and written to the results file (False: checkpoints only).
    counter: the key of Packing.counters it holds (an engine counter of the packing),
    motions: the motion models whose packings have it (empty: every model), and containers
    the containers whose cases have it (a key of CONTAINERS; empty: every container)."""

    name: str
    stage: str
    unit: str
    description: str
    axes: tuple[str, ...] = ()
    dtype: str = "f8"
    summarized: bool = False
    mixtures_only: bool = False
    in_results: bool = True
    counter: str = ""
    motions: tuple[str, ...] = ()
    containers: tuple[str, ...] = ()

    def __post_init__(self):
        if self.stage not in STAGES:
            raise ValueError(f"quantity {self.name}: stage {self.stage!r} is none of "
                             f"{', '.join(STAGES)}")
        unknown = [m for m in self.motions if m not in MOTION_MODELS]
        if unknown:
            raise ValueError(f"quantity {self.name}: motion {unknown[0]!r} is none of "
                             f"{', '.join(MOTION_MODELS)}")
        unknown = [c for c in self.containers if c not in CONTAINERS]
        if unknown:
            raise ValueError(f"quantity {self.name}: container {unknown[0]!r} is none of "
                             f"{', '.join(CONTAINERS)}")

    def for_container(self, container: str | None) -> bool:
        """Whether cases in that container have it (None: any container)."""
        return container is None or not self.containers or container in self.containers

    def for_motion(self, motion: str | None) -> bool:
        """Whether packings of that motion model have it (None: any model)."""
        return motion is None or not self.motions or motion in self.motions


def _counter(key: str, description: str, motions: tuple[str, ...] = ()) -> Quantity:
    """The per-packing quantity n_<key>: Packing.counters[key], summed over its spheres."""
    return Quantity(f"n_{key}", "packing", "1", description, dtype="i8", counter=key,
                    motions=motions)


_L = LENGTH_UNIT
_BOX = ("box",)
_TUBE = ("tube",)
QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    # analysis.analyse, per packing: the band figures the window is made of (checkpoints only)
    Quantity("porosity_bands", "packing", "1",
             "x profile over the window's y range in each height band",
             ("band", "x"), in_results=False, containers=_BOX),
    Quantity("solid_volume_bands", "packing", f"{_L}3",
             "solid volume of each size class in the core and each band",
             ("band", "class"), in_results=False, containers=_BOX),
    Quantity("coordination_bands", "packing", "1",
             "sum of the coordination numbers of the centres in each band, and their count",
             ("band", "sum_count"), in_results=False, containers=_BOX),
    Quantity("wall_contacts_bands", "packing", "1",
             "spheres touching each side wall in its window face and each band",
             ("band", "wall"), in_results=False, containers=_BOX),
    # analysis.analyse, per packing, written as computed
    Quantity("porosity_z", "packing", "1",
             "porosity profile along z over the window's x-y rectangle (a tube: its whole "
             "cross-section) (replica, z)", ("z",), summarized=True),
    Quantity("bed_top", "packing", _L, "height of the highest sphere top max(z + r)"),
    Quantity("stuck_fraction", "packing", "1", "fraction of the spheres stuck by adhesion",
             summarized=True),
    Quantity("rested_fraction", "packing", "1",
             "fraction of the spheres at rest on three supports", summarized=True),
    Quantity("n_spheres", "packing", "1", "spheres in the packing", dtype="i8"),
    Quantity("n_by_class", "packing", "1", "spheres per size class (replica, class)",
             ("class",), dtype="i8"),
    Quantity("n_bottom", "packing", "1", "spheres resting on the bottom", dtype="i8"),
    Quantity("n_stuck", "packing", "1", "spheres stuck by adhesion", dtype="i8"),
    Quantity("n_rested", "packing", "1", "spheres at rest on three supports", dtype="i8"),
    Quantity("solid_volume", "packing", f"{_L}3", "solid volume of the packing"),
    Quantity("solid_fraction_z_by_class", "packing", "1",
             "solid fraction of each class along z (replica, class, z)", ("class", "z"),
             summarized=True, mixtures_only=True),
    # analysis.analyse, per packing: the engine's counters (Packing.counters), summed over the
    # spheres of the packing; those of one motion model only where the other has no such event
    _counter("events", "events of the settle steps (contacts met, lift-offs, turns, ...)"),
    _counter("random_ties", "unstable equilibria left in a random direction from the stream"),
    _counter("degenerate_solves", "support problems with no admissible motion (docs/model.md, "
             "ties and degenerate geometry)", ("quasistatic",)),
    _counter("blocked_arcs", "arcs blocked by a just-released support they would re-enter "
             "(solved again without them)", ("quasistatic",)),
    _counter("level_snaps", "spheres with no admissible motion lowered to the floor or a "
             "support's equator", ("quasistatic",)),
    _counter("rest_gaps_closed", "rests moved onto all three supports (a support rejoined "
             "where it was left was over 1e-12 r away)", ("quasistatic",)),
    _counter("groove_gaps_closed", "spheres met in the groove of the tube wall and a sphere, "
             "moved onto all three (the sphere met was over 1e-12 r away)", ("quasistatic",)),
    _counter("impacts", "impacts that changed the velocity (plastic, normal part removed)",
             ("inertial",)),
    _counter("lift_offs", "lift-offs from a support (its push reached zero)", ("inertial",)),
    _counter("turns", "turning points on a circle (the speed reached zero)", ("inertial",)),
    _counter("rest_rule", "rests reached with kinetic energy left (the rest rule fired)",
             ("inertial",)),
    _counter("integrated_slides", "slides on one support integrated (a spherical pendulum)",
             ("inertial",)),
    _counter("collapse_rule", "impacts after which a slowly leaving contact was kept "
             "(the collapse rule fired)", ("inertial",)),
    _counter("held_by_adhesion", "rests held on three contacts by their adhesion pulls "
             "(recorded as stuck)", ("inertial",)),
    # analysis.analyse, per packing in a tube: its window is the config's (or the default)
    Quantity("porosity_radial", "packing", "1",
             "radial porosity profile against the distance from the tube wall in the window "
             "(replica, wall_distance)", ("wall_distance",), summarized=True, containers=_TUBE),
    Quantity("window_porosity", "packing", "1",
             "porosity of the window: the tube's whole cross-section between its z0 and z1",
             summarized=True, containers=_TUBE),
    Quantity("core_porosity", "packing", "1",
             "porosity of the window's core: the coaxial cylinder 3 diameters clear of the tube "
             "wall (as the box's core of its side walls) between z0 and z1 (nan if the tube is "
             "no wider than 6 d)", summarized=True, containers=_TUBE),
    Quantity("tube_wall_contact_density", "packing", f"{_L}-2",
             "spheres touching the tube wall with their centre in the window (z0 <= z < z1), "
             "per area of the wall there, pi D (z1 - z0)", summarized=True, containers=_TUBE),
    # analysis.measure, once the case's window is known
    Quantity("porosity", "window", "1", "porosity profile along x of each packing (replica, x)",
             ("x",), summarized=True, containers=_BOX),
    Quantity("bulk_porosity", "window", "1",
             "porosity of the window's core (3 diameters clear of side walls)", summarized=True,
             containers=_BOX),
    Quantity("bulk_porosity_bands", "window", "1",
             "porosity of the core in each height band (replica, band)", ("band",),
             summarized=True, containers=_BOX),
    Quantity("porosity_drift", "window", "1",
             "change of core porosity across the window (slope x height)", summarized=True,
             containers=_BOX),
    Quantity("mean_coordination", "window", "1",
             "mean contacts per sphere (spheres, walls, floor) in the window", summarized=True,
             containers=_BOX),
    Quantity("wall_contact_density", "window", f"{_L}-2",
             "spheres touching each side wall per area of its window face", ("wall",),
             summarized=True, containers=_BOX),
    Quantity("window", "window", _L,
             "measuring window [[x0, x1], [y0, y1], [z0, z1]], the case's own",
             ("axis", "bounds"), containers=_BOX),
    Quantity("class_fraction", "window", "1",
             "volume fraction of each size class in the window core's solid", ("class",),
             summarized=True, mixtures_only=True, containers=_BOX),
    Quantity("composition_drift", "window", "1",
             "change of each class fraction across the window (slope x height)", ("class",),
             summarized=True, mixtures_only=True, containers=_BOX),
    Quantity("porosity_folded", "fold", "1",
             "profile averaged over the walls x=0 and x=lx (replica, distance)", ("distance",),
             summarized=True, containers=_BOX),
    # the task's record
    Quantity("seed_entropy", "task", "1",
             "SeedSequence entropy [base_seed, case, replica] of each packing", ("entropy",),
             dtype="i8"),
    Quantity("stop_reason", "task", "", "why filling stopped", dtype="str"),
    # case-wide
    Quantity("adhesion_radii", "case", _L, "radii at which the hamaker adhesion is evaluated",
             ("radius",)),
    Quantity("adhesion_force_ratio", "case", "1",
             "F/(m g) of a sphere (row radius) on a support (column)", ("radius", "radius")),
    Quantity("adhesion_K", "case", "1",
             "K = min(1, F/(m g)) of a sphere (row radius) on a support (column)",
             ("radius", "radius")),
    Quantity("adhesion_wall_force_ratio", "case", "1",
             "F/(m g) of a sphere on a wall (0 without wall adhesion)", ("radius",)),
    Quantity("adhesion_K_wall", "case", "1", "K_wall = min(1, F/(m g)) of a sphere on a wall",
             ("radius",)),
    # run-dependent
    Quantity("build_seconds", "timing", "s", "engine time of the packing"),
    Quantity("analysis_seconds", "timing", "s",
             "time of check() and of the analysis of the packing"),
    Quantity("rank", "timing", "1", "MPI rank that computed the packing", dtype="i8"),
    Quantity("session", "timing", "1",
             "which run (0 first, 1 after the first --resume, ...) computed it", dtype="i8"),
)}


def quantity(name: str) -> Quantity:
    """The registered quantity of that name; a KeyError that says where to register it."""
    try:
        return QUANTITIES[name]
    except KeyError:
        raise KeyError(f"{name!r} is not a registered quantity (packbed/quantities.py)") from None


def of_stage(stage: str, *, mixture: bool = True, motion: str | None = None,
             container: str | None = None) -> tuple[Quantity, ...]:
    """The quantities a stage produces, in registry order; mixture=False leaves out those that
    exist for mixtures only, a motion model those its packings do not have, a container (a
    key of CONTAINERS) those its cases do not have."""
    if stage not in STAGES:
        raise ValueError(f"stage {stage!r} is none of {', '.join(STAGES)}")
    return tuple(q for q in QUANTITIES.values()
                 if q.stage == stage and (mixture or not q.mixtures_only)
                 and q.for_motion(motion) and q.for_container(container))


def summarized() -> tuple[str, ...]:
    """Names of the quantities whose mean, standard error and count are written too."""
    return tuple(q.name for q in QUANTITIES.values() if q.summarized)


def summary_names(name: str) -> tuple[str, str, str]:
    """The datasets of a summarised quantity's mean, standard error and count."""
    if not quantity(name).summarized:
        raise ValueError(f"quantity {name!r} is not summarised (packbed/quantities.py)")
    return tuple(name + suffix for suffix in SUMMARY_SUFFIXES)


def scaled_axis(name: str) -> str | None:
    """The dimension scale on the last axis of a quantity's datasets (None: none)."""
    axes = quantity(name).axes
    return axes[-1] if axes and axes[-1] in SCALED_AXES else None


def checkpoint_signature() -> dict[str, dict[str, object]]:
    """What a checkpoint record holds per packing: each quantity analysis.analyse saves, with
    unit, dtype and axes. The manifest keeps it; --resume compares it with this version's."""
    return {q.name: {"unit": q.unit, "dtype": q.dtype, "axes": list(q.axes)}
            for q in of_stage("packing")}


def signature_differences(stored: dict | None) -> str | None:
    """How a manifest's checkpoint signature differs from this version's, in one line (None:
    the same): quantities missing, extra, or with another unit, dtype or axes."""
    if stored is None:
        return "its manifest records no quantities (written by an earlier packbed)"
    now = checkpoint_signature()
    parts = []
    missing = [n for n in now if n not in stored]
    extra = [n for n in stored if n not in now]
    changed = [n for n in now if n in stored and stored[n] != now[n]]
    for what, names in (("missing", missing), ("no longer computed", extra),
                        ("changed unit, dtype or axes", changed)):
        if names:
            parts.append(f"{what}: {', '.join(names)}")
    return "; ".join(parts) or None


def markdown_table() -> str:
    """The table of docs/output-format.md: one row per quantity, in registry order."""
    rows = ["| quantity | axes | units | summarised | computed by | content |",
            "| --- | --- | --- | --- | --- | --- |"]
    for q in QUANTITIES.values():
        per_packing = q.stage != "case" and q.in_results  # a record is one packing
        axes = ", ".join(("replica", *q.axes) if per_packing else q.axes)
        where = {"packing": "analyse", "window": "measure", "fold": "fold", "task": "record",
                 "case": "case-wide", "timing": "timing/"}[q.stage]
        notes = [] if q.in_results else ["checkpoints only"]
        if q.mixtures_only:
            notes.append("mixtures only")
        if q.motions:
            notes.append(f"motion: {', '.join(q.motions)} only")
        if q.containers:
            notes.append(f"{', '.join(q.containers)} only")
        note = f" ({'; '.join(notes)})" if notes else ""
        rows.append(f"| `{q.name}` | {axes} | {q.unit or '-'} | "
                    f"{'yes' if q.summarized else 'no'} | {where} | {q.description}{note} |")
    return "\n".join(rows) + "\n"
