"""Build one packing: validated inputs, the deposition kernel, and the resulting bed.

All lengths are dimensionless (the paper scales by the container size: the default box is the unit
cube). The kernel is handed plain arrays; everything that can be checked is checked here first.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from packbed import params as tree
from packbed.container import CylindricalContainer, RectangularContainer
from packbed.kernels import deposition as _dep
from packbed.kernels import filling as _fill
from packbed.kernels import grid as _grid
from packbed.kernels import inertial as _inertial
from packbed.kernels import search as _search
from packbed.kernels import verify as _verify
from packbed.kernels.adhesion import ADHESION_CONSTANT, ADHESION_HAMAKER, hamaker_force_ratio
from packbed.kernels.filling import MOTION_MODELS
from packbed.kernels.grid import grid_insert, make_grids
from packbed.params import REQUIRED, block, param

ON_BOTTOM = _dep.ON_BOTTOM
STUCK = _dep.STUCK
RESTED = _dep.RESTED
STATUS_NAMES = {ON_BOTTOM: "bottom", STUCK: "stuck", RESTED: "rested"}

# Solid fraction assumed to size the first allocation, for one size and for mixtures (which pack
# denser); the arrays grow by a quarter when it is exceeded.
_ALLOCATION_PACKING_FRACTION = (0.62, 0.8)
# Cell edge of each class grid, in radii of its largest sphere; coarser where the bed would have
# more cells over the floor than its estimated spheres split among the classes (a thin bed on a
# wide floor), but never below _FLOOR_CELLS_MIN columns per class.
_CELL_FACTOR = 4.0
_FLOOR_CELLS_MIN = 65_536
# Packing fraction of sequential deposition at K = 0 and K = 1 (docs: anchors), for estimates.
_PHI_K0, _PHI_K1 = 0.58, 0.15
_STOP_NAMES = {
    _fill.STOP_BED_FULL: "bed_full",
    _fill.STOP_SOLID_VOLUME: "max_solid_volume",
}


def _require(condition: bool, name: str, value, allowed: str) -> None:
    if not condition:
        raise tree.bad(name, value, allowed)


def _finite_positive(name: str, value) -> float:
    _require(
        isinstance(value, (int, float)) and not isinstance(value, bool),
        name,
        value,
        "must be a number",
    )
    value = float(value)
    _require(math.isfinite(value) and value > 0.0, name, value, "must be finite and > 0")
    return value


@dataclass(frozen=True)
class Box(RectangularContainer):
    """Rectangular container [0, lx] x [0, ly] with its floor at z = 0, filled up to height.

    Its walls, kernel arrays and geometry: packbed.container.RectangularContainer."""

    lx: float = param(1.0, "length along x, the profile axis", tree.number(0.0, lo_open=True),
                      unit="L")
    ly: float = param(1.0, "width along y", tree.number(0.0, lo_open=True), unit="L")
    height: float = param(1.0, "bed height: filling stops when a sphere would stick out above it",
                          tree.number(0.0, lo_open=True), unit="L")

    def __post_init__(self):
        tree.check_leaves(self, "box")


@dataclass(frozen=True)
class Tube(CylindricalContainer):
    """Vertical cylindrical tube of inner diameter D with its floor at z = 0, filled up to height.

    Its wall, kernel arrays and geometry: packbed.container.CylindricalContainer."""

    diameter: float = param(REQUIRED, "inner diameter D of the tube",
                            tree.number(0.0, lo_open=True), unit="L")
    height: float = param(REQUIRED, "bed height: filling stops when a sphere would stick out above "
                          "it", tree.number(0.0, lo_open=True), unit="L")

    def __post_init__(self):
        tree.check_leaves(self, "box.tube")


@dataclass(frozen=True)
class DiscreteSizes:
    """Discrete size fractions: radii and the solid volume fraction of each."""

    radii: tuple[float, ...] = param(
        (0.05,), "sphere radii, one per fraction",
        tree.vector(tree.number(0.0, lo_open=True), what="numbers > 0"), unit="L", vector=True)
    fractions: tuple[float, ...] = param(
        (1.0,), "solid volume fraction of each radius (they sum to 1)",
        tree.vector(tree.number(0.0, 1.0), what="numbers in [0, 1]"), vector=True)
    stages: tuple[int, ...] | None = param(
        None, "the feed stage of each radius (0, 1, ...): stage 0's sizes are fed, mixed by "
        "their fractions, until the bed is full (stopping.max_overflows), then stage 1's onto "
        "that bed, and so on (a sand bed, then the admixture it filters); the fractions then "
        "weigh the sizes within a stage only (how much of a stage goes in is set by the bed); "
        "null: every size at once",
        tree.optional(tree.vector(tree.integer(0), what="stage numbers >= 0")), vector=True)

    def __post_init__(self):
        tree.check_leaves(self, "sizes")
        radii, fractions, stages = self.radii, self.fractions, self.stages
        repeated = sorted({r for r in radii if radii.count(r) > 1})
        if repeated:
            raise tree.bad("sizes.radii", radii,
                           f"distinct radii ({tree.show(repeated[0])} is given more than once: "
                           "one size fraction per radius, with the sum of its volume fractions)")
        if len(fractions) != len(radii):
            raise tree.bad("sizes.fractions", fractions,
                           f"one fraction per radius (radii has {len(radii)})")
        total = math.fsum(fractions)
        if abs(total - 1.0) > 1e-9:
            raise tree.bad("sizes.fractions", fractions,
                           f"fractions that sum to 1 (they sum to {total:.12g})")
        if stages is not None:
            if len(stages) != len(radii):
                raise tree.bad("sizes.stages", stages,
                               f"one stage per radius (radii has {len(radii)})")
            if set(stages) != set(range(max(stages) + 1)):
                raise tree.bad("sizes.stages", stages,
                               f"stages numbered from 0 up with none left out (here 0 to "
                               f"{max(stages)})")
            for stage in range(max(stages) + 1):
                if not any(f > 0.0 for f, s in zip(fractions, stages, strict=True) if s == stage):
                    raise tree.bad("sizes.fractions", fractions,
                                   f"a fraction above 0 in every feed stage (stage {stage} has "
                                   "none)")

    @property
    def max_radius(self) -> float:
        return max(self.radii)

    @property
    def n_stages(self) -> int:
        """Stages of the feed (sizes.stages; 1: every size at once)."""
        return 1 if self.stages is None else max(self.stages) + 1

    def number_probabilities(self, stage: int | None = None) -> np.ndarray:
        """Probability of drawing each fraction, so deposited volume fractions match on average:
        over the whole mixture, or (stage given) over that feed stage's sizes alone."""
        weights = np.asarray(self.fractions) / np.asarray(self.radii) ** 3
        if stage is not None and self.stages is not None:
            weights = np.where(np.asarray(self.stages) == stage, weights, 0.0)
        return weights / weights.sum()

    def stage_cdfs(self) -> list[np.ndarray]:
        """The kernel's cumulative draw probabilities of each feed stage, over all the radii (a
        class outside the stage has probability 0, so its step of the CDF is flat)."""
        cdfs = []
        for stage in range(self.n_stages):
            probabilities = self.number_probabilities(stage)
            cdf = np.cumsum(probabilities)
            cdf[np.flatnonzero(probabilities)[-1]:] = 1.0  # no draw past the stage's last class
            cdfs.append(cdf)
        return cdfs

    def mean_sphere_volume(self) -> float:
        return float(
            self.number_probabilities() @ (4.0 / 3.0 * np.pi * np.asarray(self.radii) ** 3)
        )


def _normal_cdf(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


@dataclass(frozen=True)
class LogNormalSizes:
    """Continuous radii: a log-normal distribution by volume, truncated to [r_min, r_max].

    median_radius is the volume-weighted (mass) median and sigma the standard deviation of ln r, as
    sieve analyses report them. By number, the radii are then log-normal with median
    median_radius * exp(-3 sigma^2), which is what is sampled.
    """

    median_radius: float = param(REQUIRED, "volume-weighted median radius",
                                 tree.number(0.0, lo_open=True), unit="L", example=0.02)
    sigma: float = param(REQUIRED, "standard deviation of ln r", tree.number(0.0, lo_open=True),
                         example=0.3)
    r_min: float = param(REQUIRED, "smallest radius", tree.number(0.0, lo_open=True), unit="L",
                         example=0.01)
    r_max: float = param(REQUIRED, "largest radius", tree.number(0.0, lo_open=True), unit="L",
                         example=0.05)

    def __post_init__(self):
        tree.check_leaves(self, "sizes.lognormal")
        _require(
            self.r_min < self.r_max,
            "sizes.lognormal.r_min",
            self.r_min,
            f"must be below sizes.lognormal.r_max = {self.r_max}",
        )
        self.inverse_cdf_table(65)  # refuses a range the sampler cannot represent, here and now

    @property
    def max_radius(self) -> float:
        return self.r_max

    def _number_mu(self) -> float:
        return math.log(self.median_radius) - 3.0 * self.sigma**2

    def inverse_cdf_table(self, points: int = 4097) -> tuple[np.ndarray, np.ndarray]:
        """(cdf, ln r) of the truncated number distribution, for inverse-CDF sampling."""
        log_r = np.linspace(math.log(self.r_min), math.log(self.r_max), points)
        mu = self._number_mu()
        phi = np.array([_normal_cdf((x - mu) / self.sigma) for x in log_r])
        span = phi[-1] - phi[0]
        if span < 1e-6:
            # The whole range far in the upper tail of the number distribution (sigma of 2.8
            # or more: its median is exp(-3 sigma^2) below the mass median), where the CDF is 1
            # to rounding: the survival function keeps the digits.
            tail = np.array([_normal_cdf(-(x - mu) / self.sigma) for x in log_r])
            phi, span = tail[0] - tail, tail[0] - tail[-1]
        _require(
            span > 0.0 and np.all(np.diff(phi) >= 0.0),
            "sizes",
            self,
            "the truncation range holds (numerically) none of the number distribution "
            f"(its median, exp(-3 sigma^2) times the mass median, is {math.exp(mu):.3g})",
        )
        return (phi - phi[0]) / span, log_r

    def class_edges(self) -> np.ndarray:
        """Radius bins (a factor 2 wide) that each get their own search grid."""
        n = max(1, math.ceil(math.log2(self.r_max / self.r_min) - 1e-12))
        return self.r_min * (self.r_max / self.r_min) ** (np.arange(n + 1) / n)

    def mean_sphere_volume(self) -> float:
        cdf, log_r = self.inverse_cdf_table(1025)
        mid = 0.5 * (log_r[1:] + log_r[:-1])
        return float(np.sum(np.diff(cdf) * 4.0 / 3.0 * np.pi * np.exp(3.0 * mid)))


# Why K_wall can only be 0 or 1: eq. (3) holds a sphere where sin(theta) <= K, and against a
# vertical wall sin(theta) = 1, so any K_wall below 1 acts exactly as 0.
WALL_K_REASON = (
    "against a vertical wall sin(theta) = 1 in the adhesion test sin(theta) <= K of eq. (3), so "
    "a value between 0 and 1 would act exactly as 0"
)


def _wall_coefficient(value, path):
    """K_wall: 0 or 1 (see WALL_K_REASON)."""
    if not tree.is_number(value) or float(value) not in (0.0, 1.0):
        raise tree.bad(path, value, f"{_wall_coefficient.allowed} ({WALL_K_REASON})")
    return float(value)


_wall_coefficient.allowed = "0 or 1"


@dataclass(frozen=True)
class ConstantAdhesion:
    """Adhesion coefficients (eq. 3): 0 never sticks, 1 sticks at the first touch."""

    K: float = param(0.0, "sphere-sphere adhesion coefficient", tree.number(0.0, 1.0))
    K_wall: float = param(0.0, "sphere-wall adhesion coefficient (a value between 0 and 1 "
                          "would act as 0: against a vertical wall sin(theta) = 1 in eq. (3))",
                          _wall_coefficient)
    classes: tuple[int, ...] | None = param(
        None, "size classes (indices into sizes.radii, 0 first; consecutive in size) between "
        "whose spheres K acts; a pair with a sphere of any other class has K = 0 (null: every "
        "pair)",
        tree.optional(tree.vector(tree.integer(0), what="class indices >= 0")), vector=True)

    def __post_init__(self):
        tree.check_leaves(self, "adhesion")

    def as_array(self, max_radius: float, class_radii=None) -> np.ndarray:
        """The kernel's adhesion array, ending with the range of radii between which K acts:
        the least and largest radius of classes (class_radii: the radius of each size class),
        or [0, inf] for every pair."""
        head = [ADHESION_CONSTANT, self.K, self.K_wall, 0.0, 0.0]
        if self.classes is None:
            return np.array([*head, 0.0, math.inf])
        if class_radii is None:
            raise ValueError("adhesion.classes needs the radius of each size class")
        chosen = [float(class_radii[c]) for c in self.classes]
        return np.array([*head, min(chosen), max(chosen)])


@dataclass(frozen=True)
class HamakerAdhesion:
    """K from eq. (2): van der Waals force A r* / (6 H0^2) against the sphere's weight m g.

    Radii in the packing are multiplied by length_scale [m] to give physical radii; then for a pair
    K = min(1, F(r*) / (m g)), so fine particles are more adhesive than coarse ones. wall: whether
    the walls attract too (with r* = 2 r).
    """

    hamaker_constant: float = param(REQUIRED, "Hamaker constant A", tree.number(0.0, lo_open=True),
                                    unit="J", example=1.0e-19)
    separation: float = param(REQUIRED, "intermolecular distance H0",
                              tree.number(0.0, lo_open=True), unit="m", example=4.0e-10)
    density: float = param(REQUIRED, "particle density", tree.number(0.0, lo_open=True),
                           unit="kg/m3", example=2650.0)
    length_scale: float = param(REQUIRED, "metres per length unit L",
                                tree.number(0.0, lo_open=True), unit="m", example=1.0e-3)
    gravity: float = param(9.81, "gravitational acceleration", tree.number(0.0, lo_open=True),
                           unit="m/s2")
    wall: bool = param(False, "whether the walls attract too (with r* = 2 r)", tree.boolean)

    def __post_init__(self):
        tree.check_leaves(self, "adhesion.hamaker")

    @property
    def beta(self) -> float:
        """Dimensionless prefactor: K = min(1, beta r* / r^3) with r, r* in packing units."""
        return self.hamaker_constant / (
            6.0
            * self.separation**2
            * (4.0 / 3.0)
            * math.pi
            * self.density
            * self.gravity
            * self.length_scale**2
        )

    def force_ratio(self, r_moving: float, r_support: float | None) -> float:
        """F_ad / (m g) of a moving sphere on a support of radius r_support (None: a wall, which
        attracts only if wall is true), by the kernel's own formula."""
        if r_support is None:
            if not self.wall:
                return 0.0
            r_support = math.inf
        return float(hamaker_force_ratio(self.beta, float(r_moving), float(r_support)))

    def coefficient(self, r_moving: float, r_support: float | None) -> float:
        """K = min(1, F_ad / (m g)) for a moving sphere on a support (None: a wall)."""
        return min(1.0, self.force_ratio(r_moving, r_support))

    def as_array(self, max_radius: float) -> np.ndarray:
        return np.array([ADHESION_HAMAKER, 0.0, 0.0, self.beta, 1.0 if self.wall else 0.0, 0.0,
                         math.inf])


def _memory_size(value, path):
    """A size in bytes: a number, or a string with a unit ("8GB", "512 MiB"); see parse_memory."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, str)):
        raise tree.bad(path, value, _memory_size.allowed)
    try:
        return parse_memory(value)
    except ValueError:
        raise tree.bad(path, value, _memory_size.allowed) from None


_memory_size.allowed = ("a number of bytes >= 1, or a string with a unit: kB, MB, GB, TB "
                        "(powers of 1000), KiB, MiB, GiB, TiB (powers of 1024)")


# Release rules of the inertial model, by the name the config uses.
RELEASES = {"top": _inertial.RELEASE_AT_TOP, "above_bed": _inertial.RELEASE_ABOVE_BED}


@dataclass(frozen=True)
class InertialMotion:
    """The inertial model's parameters (motion: inertial; docs/inertial.md)."""

    release: str = param("top", "where a sphere is released at rest: top (the paper's: at the "
                         "top of the container, so it lands at sqrt(2 g h)), or above_bed "
                         "(release_height above the highest sphere under it; 0: just above)",
                         tree.choice(*RELEASES))
    release_height: float = param(0.0, "release: above_bed: the drop height above the local bed "
                                  "top (h / d is the model's group)", tree.number(0.0), unit="L")
    g: float = param(1.0, "gravitational acceleration: sets only the time unit (paths do not "
                     "depend on it)", tree.number(0.0, lo_open=True), unit="L/T2")
    rest_energy: float = param(_inertial.REST_ENERGY, "rest rule: a sphere on a statically "
                               "stable set of contacts with kinetic energy below this fraction "
                               "of m g r is at rest", tree.number(0.0))
    collapse_rate: float = param(_inertial.COLLAPSE_RATE, "collapse rule: a contact left after "
                                 "an impact slower than this times sqrt(g r) is kept",
                                 tree.number(0.0))

    def __post_init__(self):
        tree.check_leaves(self, "inertial")
        if self.release != "above_bed" and self.release_height != 0.0:
            raise tree.bad("inertial.release_height", self.release_height,
                           "0 unless inertial.release is above_bed")

    def workspace(self) -> tuple:
        """The inertial settle step's workspace with these parameters."""
        return _inertial.make_inertial_workspace(
            g=self.g, rest_energy=self.rest_energy, release_mode=RELEASES[self.release],
            release_height=self.release_height, collapse_rate=self.collapse_rate)


Sizes = DiscreteSizes | LogNormalSizes
Adhesion = ConstantAdhesion | HamakerAdhesion


@dataclass(frozen=True)
class PackingSpec:
    """Everything that defines a packing except the random stream."""

    sizes: Sizes = block(DiscreteSizes, "sphere sizes", variants={"lognormal": LogNormalSizes})
    box: Box | Tube = block(Box, "container: a box, or a tube (box: {tube: {diameter, height}})",
                            variants={"tube": Tube})
    adhesion: Adhesion = block(ConstantAdhesion, "adhesion",
                               variants={"hamaker": HamakerAdhesion})
    max_spheres: int | None = param(None, "stop after this many spheres",
                                    tree.optional(tree.integer(1)), group="stopping")
    max_solid_volume: float | None = param(None, "stop once this solid volume is deposited",
                                           tree.optional(tree.number(0.0, lo_open=True)), unit="L3",
                                           group="stopping")
    max_overflows: int = param(0, "spheres in a row that would stick out above the bed, dropped, "
                               "before the bed is full (0: at the first; a monolayer needs "
                               "a few hundred)", tree.integer(0), group="stopping")
    max_events_per_sphere: int = param(_dep.MAX_EVENTS_PER_SPHERE,
                                       "events a sphere may take to come to rest; one that "
                                       "takes more is a failure", tree.integer(1),
                                       group="stopping")
    motion: str = param("quasistatic", "the motion model that settles each sphere: "
                        "quasistatic (steepest-descent rolling, docs/model.md) or inertial "
                        "(eqs. 4-5 with inertia, docs/inertial.md)",
                        tree.choice(*MOTION_MODELS))
    inertial: InertialMotion = block(InertialMotion, "the inertial model (motion: inertial)",
                                     when=("motion", "inertial"))
    max_memory: int | None = param(None, "refuse a packing whose estimated memory is above "
                                   "this (the memory available is always a limit)",
                                   tree.optional(_memory_size), unit="bytes", sweep=False,
                                   group="stopping")

    def __post_init__(self):
        for name in ("sizes", "box", "adhesion", "inertial"):
            tree.check_block(self, name, getattr(self, name))
        tree.check_leaves(self, "")
        if self.motion != "inertial" and self.inertial != InertialMotion():
            given = {f.name: getattr(self.inertial, f.name)
                     for f in fields(InertialMotion)
                     if getattr(self.inertial, f.name) != getattr(InertialMotion(), f.name)}
            raise tree.bad("inertial", given, f"its defaults unless motion is inertial (motion "
                           f"is {self.motion}: set motion: inertial to use them)")
        classes = getattr(self.adhesion, "classes", None)
        if classes is not None:
            radii = getattr(self.sizes, "radii", ())
            _require(isinstance(self.sizes, DiscreteSizes) and max(classes) < len(radii),
                     "adhesion.classes", list(classes),
                     f"must be indices of the discrete sizes' radii (0 to {len(radii) - 1})"
                     if radii else "needs discrete sizes (sizes.radii)")
            chosen = [radii[c] for c in classes]
            between = {c for c, r in enumerate(radii) if min(chosen) <= r <= max(chosen)}
            _require(between == set(classes), "adhesion.classes", list(classes),
                     "must be consecutive in size (every class whose radius lies between "
                     f"theirs listed too: {sorted(between)})")
        d = 2.0 * self.sizes.max_radius
        fits, rule = self.box.fits(d)
        kind = self.box.kind
        _require(fits, "sizes.radii", self.sizes.max_radius,
                 f"the largest sphere (diameter {d:g}) must fit in the {kind} ({rule})")
        _require(self.motion in self.box.motions, "motion", self.motion,
                 f"{' or '.join(self.box.motions)} in a {kind} (its walls are known to these "
                 "motion models' kernels only)")


@dataclass(frozen=True, eq=False)
class Packing:
    """A finished bed: spheres in deposition order, how each came to rest, and run figures.

    status: ON_BOTTOM, STUCK or RESTED. supports: up to three contact ids per sphere (sphere
    indices, walls by the contact ids of spec.box.walls, NO_SUPPORT unused); a stuck sphere's
    first support is the one it stuck to.
    """

    spec: PackingSpec
    centers: np.ndarray
    radii: np.ndarray
    size_class: np.ndarray
    status: np.ndarray
    supports: np.ndarray
    stop_reason: str
    seconds: float
    counters: dict

    @property
    def n_spheres(self) -> int:
        return int(self.radii.size)

    @property
    def solid_volume(self) -> float:
        return float(np.sum(4.0 / 3.0 * np.pi * self.radii**3))

    @property
    def stage(self) -> np.ndarray:
        """The feed stage each sphere came with (sizes.stages; all 0 for a single feed)."""
        stages = getattr(self.spec.sizes, "stages", None)
        if stages is None:
            return np.zeros(self.n_spheres, dtype=np.int64)
        return np.asarray(stages, dtype=np.int64)[self.size_class]

    def stage_counts(self) -> np.ndarray:
        """Spheres of each feed stage, in feed order (one stage for a single feed)."""
        return np.bincount(self.stage, minlength=getattr(self.spec.sizes, "n_stages", 1))

    def status_counts(self) -> dict:
        """Number of spheres that lie on the bottom, stuck, or rested on three supports."""
        return {
            name: int(np.count_nonzero(self.status == code)) for code, name in STATUS_NAMES.items()
        }


class DepositionError(RuntimeError):
    """The engine could not place a sphere: which one (its index in the bed, None for a single
    drop) and its last position, also in the message."""

    def __init__(self, message: str, *, sphere: int | None = None,
                 position: tuple[float, float, float] | None = None):
        super().__init__(message)
        self.sphere = sphere
        self.position = position


def report_hint(spec: PackingSpec | None = None) -> str:
    """What a user should do with a DepositionError: an engine defect, never bad input, unless
    the spec lowered the event budget below its default (then the budget is the likely cause)."""
    from packbed import __version__

    default = PackingSpec.max_events_per_sphere
    if spec is not None and spec.max_events_per_sphere < default:
        return (f"The event budget max_events_per_sphere = {spec.max_events_per_sphere} is below "
                f"its default {default}: raise it")
    return (
        f"This is a defect of the engine (packbed {__version__}), not of the input: please "
        "report it with the command line or config and the seed, which reproduce it exactly"
    )


def _size_arrays(sizes: Sizes):
    """Arrays the kernel samples radii from, and the grid classes with their largest radius."""
    if isinstance(sizes, DiscreteSizes):
        radii = np.asarray(sizes.radii, dtype=np.float64)
        return (_fill.SIZES_DISCRETE, sizes.stage_cdfs()[0], radii, np.zeros(1), radii.copy())
    cdf, log_r = sizes.inverse_cdf_table()
    edges = sizes.class_edges()
    return (_fill.SIZES_TABULATED, cdf, log_r, edges, edges[1:].copy())


def _initial_capacity(spec: PackingSpec) -> int:
    """Rows of the first allocation: max_spheres, unless the box holds far fewer (a generous
    bound from its volume, or from max_solid_volume); build_packing grows them if needed."""
    mixture = not (isinstance(spec.sizes, DiscreteSizes) and len(spec.sizes.radii) == 1)
    fraction = _ALLOCATION_PACKING_FRACTION[int(mixture)]
    volume = spec.box.volume * fraction
    if spec.max_solid_volume is not None:
        volume = min(volume, spec.max_solid_volume * 1.05)
    bound = int(volume / spec.sizes.mean_sphere_volume() * 1.05) + 1000
    return bound if spec.max_spheres is None else min(int(spec.max_spheres), bound)


def _estimated_fraction(spec: PackingSpec) -> float:
    """Solid fraction expected for the adhesion of spec (between the K = 0 and K = 1 figures)."""
    adhesion = spec.adhesion
    if isinstance(adhesion, ConstantAdhesion):
        k = adhesion.K
    else:
        k = adhesion.coefficient(spec.sizes.max_radius, spec.sizes.max_radius)
    return _PHI_K0 + (_PHI_K1 - _PHI_K0) * k


def estimate_spheres(spec: PackingSpec) -> int:
    """Rough number of spheres of a packing of spec (for ordering tasks, memory and grids)."""
    volume = _estimated_fraction(spec) * spec.box.volume
    if spec.max_solid_volume is not None:
        volume = min(volume, spec.max_solid_volume)
    n = volume / spec.sizes.mean_sphere_volume()
    if spec.max_spheres is not None:
        n = min(n, spec.max_spheres)
    return max(1, round(n))


def estimated_bed_height(spec: PackingSpec) -> float:
    """Rough height of the bed of spec (the container's, unless max_spheres or max_solid_volume
    stop it lower): estimate_spheres at the expected solid fraction over the floor."""
    volume = estimate_spheres(spec) * spec.sizes.mean_sphere_volume()
    return min(spec.box.height,
               volume / (_estimated_fraction(spec) * spec.box.cross_section_area))


def _cell_sizes(spec: PackingSpec, class_rmax: np.ndarray) -> np.ndarray:
    """Cell edge of each class grid: _CELL_FACTOR radii, or coarser so that its columns over the
    floor are at most max(_FLOOR_CELLS_MIN, estimated spheres / classes) (a bed that thin has
    few spheres per coarse cell). The grid leaves no trace in the packing."""
    columns = max(_FLOOR_CELLS_MIN, estimate_spheres(spec) / class_rmax.size)
    floor_cell = math.sqrt(spec.box.cross_section_area / columns)
    return np.maximum(_CELL_FACTOR * class_rmax, floor_cell)


def _adhesion_array(spec: PackingSpec) -> np.ndarray:
    """The kernel's adhesion array of spec (a constant K limited to some classes knows their
    radii from the discrete sizes)."""
    if isinstance(spec.adhesion, ConstantAdhesion):
        return spec.adhesion.as_array(spec.sizes.max_radius, getattr(spec.sizes, "radii", None))
    return spec.adhesion.as_array(spec.sizes.max_radius)


def _kernel_inputs(spec: PackingSpec) -> dict[str, np.ndarray | int]:
    """The fixed inputs of the deposition kernel for spec: sizes, adhesion, box, walls, and the
    grids (with the layers a first sphere needs; build_packing grows them with the bed)."""
    box, wall_normals, wall_offsets = spec.box.kernel_arrays()
    size_mode, size_cdf, size_values, class_edges, class_rmax = _size_arrays(spec.sizes)
    grid_sizes, layout, head, column_top = make_grids(
        _cell_sizes(spec, class_rmax), class_rmax, box, _grid_margin(spec)
    )
    return {
        "size_mode": size_mode, "size_cdf": size_cdf, "size_values": size_values,
        "class_edges": class_edges, "adhesion": _adhesion_array(spec),
        "box": box, "wall_normals": wall_normals, "wall_offsets": wall_offsets,
        "grid_sizes": grid_sizes, "layout": layout, "head": head, "column_top": column_top,
        "grow_at": _grow_height(spec, _grid.covered_height(grid_sizes, layout)),
        "inertial_workspace": spec.inertial.workspace() if spec.motion == "inertial" else None,
    }


def _grid_margin(spec: PackingSpec) -> float:
    """Height the grids hold above the highest centre: two largest diameters (a new sphere
    rests at most one largest diameter above a centre)."""
    return 4.0 * spec.sizes.max_radius


def _grow_height(spec: PackingSpec, covered: float) -> float:
    """Centre height at which deposit() stops for the grids to grow: the next sphere could rest
    at up to one largest diameter above it (a millionth of a radius spare for rounding)."""
    return covered - 2.0 * spec.sizes.max_radius * (1.0 + 1e-6)


def _grow(spec: PackingSpec, inputs: dict, top: float) -> None:
    """Grow the grids in inputs to hold centres up to top plus _grid_margin (geometrically)."""
    layout, head, covered = _grid.grow_grids(
        inputs["grid_sizes"], inputs["layout"], inputs["head"], top + _grid_margin(spec)
    )
    inputs.update(layout=layout, head=head, grow_at=_grow_height(spec, covered))


_UNITS = {"": 1, "b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
          "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}


def parse_memory(text: str | int | float) -> int:
    """Bytes from a number of bytes or a size with a unit: '512MB', '2 GiB', '1.5e9'."""
    match = re.fullmatch(r"\s*((?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:e[+-]?[0-9]+)?)\s*([a-z]*)\s*",
                         str(text).lower())
    unit = match and _UNITS.get(match.group(2))
    value = float(match.group(1)) * unit if unit else math.nan
    if not (math.isfinite(value) and value >= 1):
        raise ValueError(
            f"{text!r} is not a memory size: give bytes or a number with one of the units "
            "kB, MB, GB, TB (powers of 1000) or KiB, MiB, GiB, TiB (powers of 1024)"
        )
    return int(value)


def format_bytes(n: float) -> str:
    """A size for people: '58.2 GB', '731 kB'."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def available_memory() -> int | None:
    """Bytes this process can still allocate: the machine's available memory, and the limit of
    its control group (a batch job's allocation) when there is one; None if neither is known."""
    found = []
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
    except OSError:
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as limit, \
                open("/sys/fs/cgroup/memory.current") as used:
            text = limit.read().strip()
            if text != "max":
                found.append(max(0, int(text) - int(used.read().strip())))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def resident_memory() -> int | None:
    """Bytes this process holds in memory now (Linux VmRSS), None where it is not known."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


@dataclass(frozen=True)
class MemoryEstimate:
    """What a build of a spec and its check() are expected to hold: spheres, the rows of their
    arrays (capacity), the search grids (during the build), check()'s arrays (after it, beside
    the packing) and, for a sweep, its analysis's arrays (after check, beside the packing; 0
    outside a sweep: packbed.analysis.packing_memory). The peak is the largest phase."""

    spheres: int
    capacity: int
    grid_bytes: int
    check_bytes: int
    analysis_bytes: int = 0

    @property
    def bytes(self) -> int:
        bed = self.capacity * BED_BYTES_PER_SPHERE
        return bed + max(self.grid_bytes, self.check_bytes, self.analysis_bytes)

    def describe(self) -> str:
        phases = [f"search grids, {format_bytes(self.grid_bytes)}",
                  f"check()'s arrays, {format_bytes(self.check_bytes)}"]
        if self.analysis_bytes:
            phases.append(f"the analysis's arrays, {format_bytes(self.analysis_bytes)}")
        return (
            f"about {format_bytes(self.bytes)} (an estimated {self.spheres:,} spheres, arrays "
            f"for {self.capacity:,} at {BED_BYTES_PER_SPHERE} B each, then the largest of the "
            f"{', '.join(phases[:-1])} and {phases[-1]})"
        )


def _check_bytes(spheres: int, class_rmax: np.ndarray, area: float, bed_height: float) -> int:
    """check()'s arrays for a bed of this many spheres: per sphere, and per cell of its class
    grids (cells one class diameter wide over the floor and the bed's height, at least one layer;
    at most verify.CELLS_PER_SPHERE per sphere in all)."""
    diameters = 2.0 * class_rmax
    cells = float(np.sum(area / diameters**2 * np.maximum(1.0, bed_height / diameters)))
    cells = min(cells, _verify.CELLS_PER_SPHERE * spheres)
    return int(spheres * _verify.CHECK_BYTES_PER_SPHERE + cells * _verify.CHECK_BYTES_PER_CELL)


def memory_estimate(spec: PackingSpec) -> MemoryEstimate:
    """Memory a build of spec and its check() will allocate: the per-sphere arrays at the
    capacity build_packing starts with (or the estimated spheres, if more), the grids' columns,
    and their layers up to the estimated bed height with the growth allowance; then check()'s
    arrays. Allocates nothing large."""
    spheres = estimate_spheres(spec)
    capacity = max(_initial_capacity(spec), spheres)
    _, _, _, _, class_rmax = _size_arrays(spec.sizes)
    cell_sizes = _cell_sizes(spec, class_rmax)
    layout = _grid.grid_layout(cell_sizes, spec.box.as_array())
    grid_sizes = np.column_stack((cell_sizes, class_rmax))
    area = spec.box.cross_section_area
    bed_height = estimated_bed_height(spec)
    layers = np.minimum(
        np.ceil(_grid.layers_needed(grid_sizes, layout, bed_height + _grid_margin(spec))
                * (1.0 + _grid.GROWTH)),
        layout[:, _grid.NZ],
    )
    columns = layout[:, _grid.NX] * layout[:, _grid.NY]
    grid_bytes = int(np.sum(columns * (8.0 + 4.0 * layers)))
    check_bytes = _check_bytes(spheres, class_rmax, area, bed_height)
    return MemoryEstimate(spheres, capacity, grid_bytes, check_bytes)


class MemoryLimitError(MemoryError):
    """A packing refused before any work: its estimated memory exceeds what is available."""


def memory_problem(spec: PackingSpec, available: int | None = None,
                   estimate: MemoryEstimate | None = None) -> str | None:
    """Why spec cannot be built in memory (one line with the estimate), or None if it fits.

    available: the bytes to compare with (default: available_memory() of this machine);
    estimate: memory_estimate(spec), or one that adds a sweep's analysis."""
    estimate = memory_estimate(spec) if estimate is None else estimate
    available = available_memory() if available is None else available
    limits = []
    if available is not None and estimate.bytes > available:
        limits.append(f"the {format_bytes(available)} of memory available")
    if spec.max_memory is not None and estimate.bytes > spec.max_memory:
        limits.append(f"max_memory = {format_bytes(spec.max_memory)}")
    if not limits:
        return None
    return (
        f"the packing needs {estimate.describe()}, more than {' and '.join(limits)}: lower "
        "max_spheres or max_solid_volume, or use a smaller container or fewer fine spheres"
    )


def _bed_arrays(capacity: int) -> dict[str, np.ndarray]:
    """The per-sphere arrays the kernel fills (grown by build_packing when full)."""
    return {
        "centers": np.empty((capacity, 3)),
        "radii": np.empty(capacity),
        "size_class": np.empty(capacity, dtype=np.int16),
        "status": np.empty(capacity, dtype=np.int8),
        "supports": np.empty((capacity, 3), dtype=np.int32),
        "next_in_cell": np.empty(capacity, dtype=np.int32),
    }


# Bytes per sphere of the arrays build_packing fills.
BED_BYTES_PER_SPHERE = sum(a.nbytes for a in _bed_arrays(1).values())


def _deposit_arguments(
    rng, n, stop, bed, inputs, solid_volume, spec, overflows, counters
) -> tuple:
    """The arguments of kernels.filling.deposit, in its order."""
    return (
        rng, n, stop, bed["centers"], bed["radii"], bed["size_class"], bed["status"],
        bed["supports"], inputs["size_mode"], inputs["size_cdf"], inputs["size_values"],
        inputs["class_edges"], inputs["adhesion"], inputs["box"], inputs["wall_normals"],
        inputs["wall_offsets"], inputs["grid_sizes"], inputs["layout"], inputs["head"],
        inputs["column_top"], bed["next_in_cell"], inputs["grow_at"], solid_volume,
        spec.max_solid_volume or 0.0, spec.max_overflows, overflows, counters,
        spec.max_events_per_sphere, inputs["inertial_workspace"],
    )


def deposit_signature(spec: PackingSpec) -> tuple:
    """numba types of the deposition kernel's arguments for spec: deposit.compile(signature)
    builds its machine code without running it (for a CPU other than this one, say)."""
    from numba import typeof

    arguments = _deposit_arguments(
        np.random.default_rng(0), 0, 1, _bed_arrays(1), _kernel_inputs(spec), np.zeros(1), spec,
        np.zeros(1, dtype=np.int64), np.zeros(_dep.N_COUNTERS, dtype=np.int64),
    )
    return tuple(typeof(a) for a in arguments)


def build_packing(
    spec: PackingSpec,
    rng: np.random.Generator,
    *,
    progress: Callable[[int, float], None] | None = None,
    chunk: int = 100_000,
) -> Packing:
    """Deposit spheres into spec.box with the random stream rng until a stop condition is met.

    Filling stops when the next sphere would rest sticking out above box.height (that sphere is
    dropped; with max_overflows, more than that many in a row), or at max_spheres, or once
    max_solid_volume is reached; a feed in stages (sizes.stages) goes on to the next stage's sizes
    when the bed is full of one, and stops when it is full of the last. progress(n, seconds) is
    called between chunks of spheres. The same spec and generator state give the same packing.
    Raises MemoryLimitError, before any work, when memory_problem(spec) says it cannot fit.
    """
    if not isinstance(spec, PackingSpec):
        raise TypeError(f"spec must be a PackingSpec, not {type(spec).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, not {type(rng).__name__}")
    problem = memory_problem(spec)
    if problem is not None:
        raise MemoryLimitError(problem)
    inputs = _kernel_inputs(spec)
    capacity = _initial_capacity(spec)
    bed = _bed_arrays(capacity)
    solid_volume = np.zeros(1)
    overflows = np.zeros(1, dtype=np.int64)
    counters = np.zeros(_dep.N_COUNTERS, dtype=np.int64)
    limit = spec.max_spheres
    stage_cdfs = spec.sizes.stage_cdfs() if isinstance(spec.sizes, DiscreteSizes) else []
    stage = 0  # the feed stage whose sizes are drawn

    n = 0
    reason = None
    start = time.perf_counter()
    while reason is None:
        if n == capacity:
            capacity = int(capacity * 1.25) + 1000
            if limit is not None:
                capacity = min(capacity, limit)
            bed = {name: np.resize(a, (capacity, *a.shape[1:])) for name, a in bed.items()}
        stop = min(n + chunk, capacity)
        n, code = _fill.deposit(
            *_deposit_arguments(
                rng, n, stop, bed, inputs, solid_volume, spec, overflows, counters
            )
        )
        if code == _fill.STOP_ERROR:
            position = tuple(float(v) for v in bed["centers"][n])
            raise DepositionError(
                f"sphere {n} (radius {bed['radii'][n]:g}) did not come to rest within "
                f"{spec.max_events_per_sphere} events; last position {list(position)}",
                sphere=n, position=position,
            )
        if code == _fill.STOP_GRID_FULL:
            _grow(spec, inputs, float(bed["centers"][:n, 2].max()))
            code = _fill.STOP_CHUNK_DONE
        elif code == _fill.STOP_BED_FULL and stage + 1 < len(stage_cdfs):
            # The bed is full of this feed stage: the next stage's sizes are fed onto it.
            stage += 1
            inputs["size_cdf"] = stage_cdfs[stage]
            overflows[0] = 0
            code = _fill.STOP_CHUNK_DONE
        if code != _fill.STOP_CHUNK_DONE:
            reason = _STOP_NAMES[code]
        elif limit is not None and n >= limit:
            reason = "max_spheres"
        if progress is not None:
            progress(n, time.perf_counter() - start)
    seconds = time.perf_counter() - start

    def trimmed(array):
        # A view when little is over-allocated (no second copy of a large bed in memory).
        return array[:n] if n >= 0.75 * capacity else array[:n].copy()

    return Packing(
        spec=spec,
        centers=trimmed(bed["centers"]),
        radii=trimmed(bed["radii"]),
        size_class=trimmed(bed["size_class"]),
        status=trimmed(bed["status"]),
        supports=trimmed(bed["supports"]),
        stop_reason=reason,
        seconds=seconds,
        counters={
            "events": int(counters[_dep.COUNT_EVENTS]),
            "random_ties": int(counters[_dep.COUNT_RANDOM_TIES]),
            "degenerate_solves": int(counters[_dep.COUNT_DEGENERATE_SOLVES]),
            "blocked_arcs": int(counters[_dep.COUNT_BLOCKED_ARCS]),
            "level_snaps": int(counters[_dep.COUNT_LEVEL_SNAPS]),
            "rest_gaps_closed": int(counters[_dep.COUNT_REST_GAPS_CLOSED]),
            "groove_gaps_closed": int(counters[_dep.COUNT_GROOVE_GAPS_CLOSED]),
            **_inertial_counters(inputs["inertial_workspace"]),
        },
    )


# The inertial model's counters in Packing.counters, by name (docs/inertial.md).
INERTIAL_COUNTERS = {
    "impacts": _inertial.COUNT_IMPACTS,
    "lift_offs": _inertial.COUNT_LIFT_OFFS,
    "turns": _inertial.COUNT_TURNS,
    "rest_rule": _inertial.COUNT_REST_RULE,
    "integrated_slides": _inertial.COUNT_PENDULUM,
    "collapse_rule": _inertial.COUNT_COLLAPSE,
    "held_by_adhesion": _inertial.COUNT_HELD,
}


def _inertial_counters(workspace) -> dict:
    """The inertial model's counters of a build (none for the quasi-static model)."""
    if workspace is None:
        return {}
    counts = workspace[_inertial.WORKSPACE_COUNTERS]
    return {name: int(counts[k]) for name, k in INERTIAL_COUNTERS.items()}


@dataclass(frozen=True)
class Drop:
    """Where one sphere dropped onto a fixed bed came to rest (see drop_sphere)."""

    center: np.ndarray
    status: int
    supports: tuple[int, ...]


def drop_sphere(
    centers,
    radii,
    radius: float,
    x: float,
    y: float,
    *,
    box: Box | None = None,
    adhesion: Adhesion | None = None,
    rng: np.random.Generator | None = None,
) -> Drop:
    """Drop one sphere of the given radius at (x, y) onto fixed spheres and return its rest.

    For probing the engine on hand-made configurations (a sphere landing exactly on top of another,
    centres in a wall plane, ...): the same kernel as build_packing, on a bed given explicitly.
    rng breaks exact ties (default: a fixed seed).
    """
    box = box or Box()
    adhesion = adhesion or ConstantAdhesion()
    rng = rng if rng is not None else np.random.default_rng(0)
    centers = np.ascontiguousarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    if centers.shape[0] != radii.size:
        raise ValueError(f"centers has {centers.shape[0]} rows but radii has {radii.size} entries")
    radius = _finite_positive("radius", radius)
    for name, value, (lo, hi) in zip(("x", "y"), (x, y), box.entry_bounds(radius), strict=True):
        _require(lo <= value <= hi, name, value,
                 f"must keep the sphere inside the walls: [{lo:g}, {hi:g}]")
    gaps = box.wall_gaps(np.array([[x, y, radius]], dtype=np.float64), [radius])
    _require(min(float(g[0]) for g in gaps.values()) >= 0.0, "(x, y)", (x, y),
             "must keep the sphere inside the walls")
    class_radii = np.unique(np.append(radii, radius))
    box_array, wall_normals, wall_offsets = box.kernel_arrays()
    top = float(centers[:, 2].max(initial=0.0)) + 4.0 * class_radii[-1]
    grid_sizes, layout, head, column_top = make_grids(
        2.0 * class_radii, class_radii, box_array, top
    )
    next_in_cell = np.empty(max(1, radii.size), dtype=np.int32)
    for i in range(radii.size):
        c = int(np.searchsorted(class_radii, radii[i]))
        grid_insert(
            i,
            c,
            centers[i, 0],
            centers[i, 1],
            centers[i, 2],
            grid_sizes,
            layout,
            head,
            column_top,
            next_in_cell,
        )
    z = _search.start_height(x, y, radius, grid_sizes, layout, column_top)
    final = np.empty(3)
    sup = np.empty(3, dtype=np.int64)
    counters = np.zeros(_dep.N_COUNTERS, dtype=np.int64)
    status = _dep.settle_sphere(
        rng,
        radius,
        float(x),
        float(y),
        z,
        centers,
        radii,
        adhesion.as_array(radius),
        box_array,
        wall_normals,
        wall_offsets,
        grid_sizes,
        layout,
        head,
        next_in_cell,
        final,
        sup,
        counters,
        _dep.make_workspace(),
        _dep.MAX_EVENTS_PER_SPHERE,
    )
    if status == _dep.FAILED:
        raise DepositionError(
            f"the sphere dropped at ({x}, {y}) did not come to rest within "
            f"{_dep.MAX_EVENTS_PER_SPHERE} events; last position {final.tolist()}",
            position=tuple(float(v) for v in final),
        )
    return Drop(
        center=final.copy(),
        status=int(status),
        supports=tuple(int(s) for s in sup if s != _dep.NO_SUPPORT),
    )
