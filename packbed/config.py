"""Sweep configuration: strict YAML mapped onto frozen dataclasses, and its expansion into cases.

The dataclasses below are the only place defaults live: the built-in config text
(DEFAULT_CONFIG_YAML, printed by ``--print-config``) is rendered from them with the comments in
their field metadata. Any sweepable parameter may be given as a list; the cases are the Cartesian
product of all lists (or an explicit ``cases:`` list of overrides). Every error is a ConfigError
whose one-line message names the key path, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from packbed.packing import MOTION_MODELS, WALL_K_REASON, PackingSpec, parse_memory
from packbed.profiles import DEFAULT_MARGIN_DIAMETERS


class ConfigError(Exception):
    """A configuration that cannot be run; the message is one line and names the key path."""


@dataclass(frozen=True)
class Sweep:
    """The alternative values of one parameter given as a list: one case per value."""

    values: tuple


# ---------------------------------------------------------------------------------------------
# Value checks: each takes (value, key path) and returns the normalised value or raises.


def _show(value: Any) -> str:
    """A value as the user wrote it in YAML, shortened to fit a one-line message."""
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_show(v) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {_show(v)}" for k, v in value.items()) + "}"
    else:
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _bad(path: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"{path}: {_show(value)} is not allowed: {allowed}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False):
    """Check for a finite number in [lo, hi] (or (lo, hi] with lo_open)."""
    if lo is None:
        allowed = "a number"
    elif hi is None:
        allowed = f"a number {'>' if lo_open else '>='} {lo:g}"
    else:
        allowed = f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]"

    def check(value, path):
        if not _is_number(value) or not math.isfinite(value):
            raise _bad(path, value, allowed)
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise _bad(path, value, allowed)
        if hi is not None and value > hi:
            raise _bad(path, value, allowed)
        return float(value)

    check.allowed = allowed
    return check


def _integer(lo: int):
    """Check for an integer >= lo (an integral float such as 1e6 is accepted)."""
    allowed = f"an integer >= {lo}"

    def check(value, path):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool) or value < lo:
            raise _bad(path, value, allowed)
        return value

    check.allowed = allowed
    return check


def _optional(inner):
    """Allow null (None) besides what inner allows."""

    def check(value, path):
        if value is None:
            return None
        try:
            return inner(value, path)
        except ConfigError:
            raise _bad(path, value, f"{inner.allowed} or null") from None

    check.allowed = f"{inner.allowed} or null"
    return check


def _choice(*options: str):
    allowed = "one of " + ", ".join(options)

    def check(value, path):
        if value not in options or not isinstance(value, str):
            raise _bad(path, value, allowed)
        return value

    check.allowed = allowed
    return check


def _wall_coefficient(value, path):
    """K_wall: 0 or 1 (see packbed.packing.WALL_K_REASON)."""
    if not _is_number(value) or float(value) not in (0.0, 1.0):
        raise _bad(path, value, _wall_coefficient.allowed)
    return float(value)


_wall_coefficient.allowed = "0 or 1 (" + WALL_K_REASON + ")"


def _boolean(value, path):
    if not isinstance(value, bool):
        raise _bad(path, value, _boolean.allowed)
    return value


_boolean.allowed = "true or false"


def _text(value, path):
    if not isinstance(value, str):
        raise _bad(path, value, _text.allowed)
    return value


_text.allowed = "a string"

# The length unit's name when the config gives none: L, the container's unit.
DEFAULT_LENGTH_UNIT = "L"


def _unit_name(value, path):
    """A unit name for labels: 1 to 16 characters, no spaces (mm, um, m, L)."""
    if not isinstance(value, str) or not 0 < len(value) <= 16 or any(c.isspace() for c in value):
        raise _bad(path, value, _unit_name.allowed)
    return value


_unit_name.allowed = "a unit name of 1 to 16 characters without spaces, e.g. mm"


def _memory_size(value, path):
    """A size in bytes: a number, or a string with a unit ("8GB", "512 MiB")."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise _bad(path, value, _memory_size.allowed)
    try:
        return parse_memory(value)
    except ValueError:
        raise _bad(path, value, _memory_size.allowed) from None


_memory_size.allowed = ("a number of bytes >= 1, or a string with a unit: kB, MB, GB, TB "
                        "(powers of 1000), KiB, MiB, GiB, TiB (powers of 1024)")


def _vector(element, *, length: int | None = None, what: str = "values"):
    """Check for a list of values each accepted by element (exactly `length` of them if given)."""
    allowed = f"a list of {length} {what}" if length else f"a non-empty list of {what}"

    def check(value, path):
        if not isinstance(value, list) or not value or (length and len(value) != length):
            raise _bad(path, value, allowed)
        return tuple(element(v, f"{path}[{i}]") for i, v in enumerate(value))

    check.allowed = allowed
    return check


def _range_pair(value, path):
    """A [lo, hi] pair of non-negative numbers with lo < hi."""
    lo, hi = _vector(_number(0.0), length=2, what="numbers")(value, path)
    if not lo < hi:
        raise _bad(path, value, "[lo, hi] with lo < hi")
    return (lo, hi)


_range_pair.allowed = "a list [lo, hi] of numbers >= 0 with lo < hi"


def _param(default, doc: str, check, *, unit: str = "1", sweep: bool = True, vector: bool = False,
           example=None, default_factory=None):
    """A config leaf: its default, a one-line doc, its check, its unit and whether it may vary."""
    meta = {"doc": doc, "check": check, "unit": unit, "sweep": sweep, "vector": vector,
            "example": example}
    if default_factory is not None:
        return field(default_factory=default_factory, metadata=meta)
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def _block(cls, doc: str, *, variants: dict | None = None) -> dict:
    """Field metadata of a nested mapping; variants name alternative dataclasses (a one-of)."""
    return {"doc": doc, "block": cls, "variants": variants or {}}


# ---------------------------------------------------------------------------------------------
# The schema. Lengths are in the container's unit L (the paper: the container size, so L = 1).

_REQUIRED = dataclasses.MISSING


@dataclass(frozen=True)
class ContainerConfig:
    """Box [0, lx] x [0, ly] with its floor at z = 0, filled up to height."""

    lx: float = _param(1.0, "length along x, the profile axis", _number(0.0, lo_open=True),
                       unit="L")
    ly: float = _param(1.0, "width along y", _number(0.0, lo_open=True), unit="L")
    height: float = _param(1.0, "bed height: filling stops when a sphere would stick out above it",
                           _number(0.0, lo_open=True), unit="L")


@dataclass(frozen=True)
class DiscreteSizesConfig:
    """Discrete size fractions: radii and the solid volume fraction of each."""

    radii: tuple[float, ...] = _param(
        (0.05,), "sphere radii, one per fraction",
        _vector(_number(0.0, lo_open=True), what="numbers > 0"), unit="L", vector=True)
    fractions: tuple[float, ...] = _param(
        (1.0,), "solid volume fraction of each radius (they sum to 1)",
        _vector(_number(0.0, 1.0), what="numbers in [0, 1]"), vector=True)


@dataclass(frozen=True)
class LogNormalSizesConfig:
    """Truncated log-normal radii by volume: mass median and standard deviation of ln r."""

    median_radius: float = _param(_REQUIRED, "volume-weighted median radius",
                                  _number(0.0, lo_open=True), unit="L", example=0.02)
    sigma: float = _param(_REQUIRED, "standard deviation of ln r", _number(0.0, lo_open=True),
                          example=0.3)
    r_min: float = _param(_REQUIRED, "smallest radius", _number(0.0, lo_open=True), unit="L",
                          example=0.01)
    r_max: float = _param(_REQUIRED, "largest radius", _number(0.0, lo_open=True), unit="L",
                          example=0.05)


@dataclass(frozen=True)
class ConstantAdhesionConfig:
    """Adhesion coefficients (eq. 3): 0 never sticks, 1 sticks at the first touch."""

    K: float = _param(0.0, "sphere-sphere adhesion coefficient", _number(0.0, 1.0))
    K_wall: float = _param(0.0, "sphere-wall adhesion coefficient: 0 or 1", _wall_coefficient)


@dataclass(frozen=True)
class HamakerAdhesionConfig:
    """K from eq. (2): van der Waals force A r* / (6 H0^2) against the sphere's weight."""

    hamaker_constant: float = _param(_REQUIRED, "Hamaker constant A", _number(0.0, lo_open=True),
                                     unit="J", example=1.0e-19)
    separation: float = _param(_REQUIRED, "intermolecular distance H0", _number(0.0, lo_open=True),
                               unit="m", example=4.0e-10)
    density: float = _param(_REQUIRED, "particle density", _number(0.0, lo_open=True),
                            unit="kg/m3", example=2650.0)
    length_scale: float = _param(_REQUIRED, "metres per length unit L",
                                 _number(0.0, lo_open=True), unit="m", example=1.0e-3)
    gravity: float = _param(9.81, "gravitational acceleration", _number(0.0, lo_open=True),
                            unit="m/s2")
    wall: bool = _param(False, "whether the walls attract too (with r* = 2 r)", _boolean)


@dataclass(frozen=True)
class StoppingConfig:
    """Extra stop conditions besides a full bed (null: not used)."""

    max_spheres: int | None = _param(None, "stop after this many spheres",
                                     _optional(_integer(1)))
    max_solid_volume: float | None = _param(None, "stop once this solid volume is deposited",
                                            _optional(_number(0.0, lo_open=True)), unit="L3")
    max_overflows: int = _param(0, "spheres in a row that would stick out above the bed, dropped, "
                                "before the bed is full (0: at the first; a monolayer needs "
                                "a few hundred)", _integer(0))
    max_events_per_sphere: int = _param(PackingSpec.max_events_per_sphere,
                                        "events a sphere may take to come to rest; one that "
                                        "takes more is a failure (see on_failure)", _integer(1))
    max_memory: int | None = _param(None, "refuse a packing whose estimated memory is above "
                                    "this (the memory available is always a limit)",
                                    _optional(_memory_size), unit="bytes", sweep=False)


@dataclass(frozen=True)
class WindowConfig:
    """Measuring window (null: y 3 diameters clear of the y walls, z the steady range)."""

    y: tuple[float, float] | None = _param(None, "[lo, hi] range of y", _optional(_range_pair),
                                           unit="L", vector=True)
    z: tuple[float, float] | None = _param(None, "[lo, hi] range of z", _optional(_range_pair),
                                           unit="L", vector=True)


@dataclass(frozen=True)
class AnalysisConfig:
    """Porosity profile along x: resolution, plane or slab average, window, folding."""

    n_points: int = _param(1001, "profile points from x = 0 to lx (or give dx instead)",
                           _integer(2))
    dx: float | None = _param(None, "profile spacing (must divide lx; replaces n_points)",
                              _optional(_number(0.0, lo_open=True)), unit="L")
    kind: str = _param("plane", "plane: porosity of the plane x = const; slab: of a slab of "
                       "width bin_width", _choice("plane", "slab"))
    bin_width: float | None = _param(None, "slab width for kind: slab (null: the spacing)",
                                     _optional(_number(0.0, lo_open=True)), unit="L")
    window: WindowConfig = field(default_factory=WindowConfig,
                                 metadata=_block(WindowConfig, "measuring window"))
    fold: bool = _param(True, "also store the average of both walls vs distance from the nearer",
                        _boolean)


@dataclass(frozen=True)
class OutputConfig:
    """What goes into the results file besides the profiles."""

    save_particles: bool = _param(False, "store every packing's spheres (large!)", _boolean,
                                  sweep=False)


@dataclass(frozen=True)
class AutoReplicasConfig:
    """replicas: {auto: ...}: packings in batches until the standard error reaches a target."""

    target_se: float = _param(_REQUIRED, "standard error to reach (of the bulk porosity, or of "
                              "every point of the x profile)", _number(0.0, lo_open=True),
                              sweep=False, example=0.001)
    quantity: str = _param("bulk", "bulk: the bulk porosity; profile: every point of the x "
                           "profile; both", _choice("bulk", "profile", "both"), sweep=False)
    min: int = _param(8, "packings before the first decision", _integer(2), sweep=False)
    max: int = _param(2000, "packings at most (the target may not be reached)", _integer(2),
                      sweep=False)
    batch: int = _param(8, "packings added per decision (a multiple of the ranks keeps "
                        "them busy)", _integer(1), sweep=False)

    def counts(self) -> list[int]:
        """The replica counts at which the standard error is evaluated: min, min + batch, ...,
        max (each is the number of packings 0..n-1 evaluated)."""
        out = [min(self.min, self.max)]
        while out[-1] < self.max:
            out.append(min(out[-1] + self.batch, self.max))
        return out


def _replicas(value, path):
    """An integer >= 1, or {auto: {target_se: ..., quantity, min, max, batch}}."""
    if isinstance(value, dict):
        if set(value) != {"auto"}:
            extra = [k for k in value if k != "auto"]
            if extra:
                raise _unknown_key(path, extra[0], ["auto"])
            raise _bad(path, value, _replicas.allowed)
        inner = _join(path, "auto")
        auto = _build(AutoReplicasConfig, _parse_block(AutoReplicasConfig, value["auto"], inner),
                      inner)
        if auto.min > auto.max:
            raise _bad(_join(inner, "min"), auto.min, f"at most max = {auto.max}")
        return auto
    try:
        return _integer(1)(value, path)
    except ConfigError:
        raise _bad(path, value, _replicas.allowed) from None


_replicas.allowed = ("an integer >= 1, or {auto: {target_se: SE, quantity: bulk|profile|both, "
                     "min: 8, max: 2000, batch: 8}}")


@dataclass(frozen=True)
class CaseTemplate:
    """One case, or with Sweep leaves a family of cases: everything that defines its packings."""

    name: str = _param("", "label of the case(s) in the output", _text, sweep=False)
    replicas: int | AutoReplicasConfig = _param(  # noqa: RUF009 (the default, 2000, is an int)
        2000, "independent packings per case, or {auto: {target_se: 0.001}} (README)",
        _replicas, sweep=False)
    motion: str = _param(PackingSpec.motion, "the motion model that settles each sphere: "
                         "quasistatic (steepest-descent rolling, docs/model.md)",
                         _choice(*MOTION_MODELS))
    container: ContainerConfig = field(default_factory=ContainerConfig,
                                       metadata=_block(ContainerConfig, "container"))
    sizes: DiscreteSizesConfig | LogNormalSizesConfig = field(
        default_factory=DiscreteSizesConfig,
        metadata=_block(DiscreteSizesConfig, "sphere sizes",
                        variants={"lognormal": LogNormalSizesConfig}))
    adhesion: ConstantAdhesionConfig | HamakerAdhesionConfig = field(
        default_factory=ConstantAdhesionConfig,
        metadata=_block(ConstantAdhesionConfig, "adhesion",
                        variants={"hamaker": HamakerAdhesionConfig}))
    stopping: StoppingConfig = field(default_factory=StoppingConfig,
                                     metadata=_block(StoppingConfig, "stop conditions"))
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig,
                                     metadata=_block(AnalysisConfig, "profiles"))


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: the seed, the output options and the case templates to expand."""

    base_seed: int = _param(2016, "packing (case c, replica r) is seeded by "
                            "SeedSequence([base_seed, c, r])", _integer(0), sweep=False)
    length_unit: str = _param(DEFAULT_LENGTH_UNIT, "name of the length unit L, e.g. mm: "
                              "labels, summary and units in the results file", _unit_name,
                              sweep=False)
    on_failure: str = _param("abort", "a packing the engine cannot build or that fails check(): "
                             "abort ends the sweep; record stores its seed, error and last "
                             "position in the results file and leaves it out of the statistics",
                             _choice("abort", "record"), sweep=False)
    output: OutputConfig = field(default_factory=OutputConfig,
                                 metadata=_block(OutputConfig, "output"))
    cases: tuple[CaseTemplate, ...] = field(default=(CaseTemplate(),))
    text: str = field(default="", compare=False, repr=False)
    source: str = field(default="<built-in default>", compare=False)


@dataclass(frozen=True)
class Case:
    """One expanded case: index (part of every seed), label, the swept values and the parameters."""

    index: int
    label: str
    params: CaseTemplate
    swept: tuple[tuple[str, Any], ...] = ()

    @property
    def auto(self) -> AutoReplicasConfig | None:
        """The replicas: {auto: ...} block of the case, or None for a fixed number."""
        value = self.params.replicas
        return value if isinstance(value, AutoReplicasConfig) else None

    @property
    def replicas(self) -> int:
        """The number of packings, or with replicas: auto the most the sweep may build."""
        auto = self.auto
        return self.params.replicas if auto is None else auto.max

    def positions(self):
        """Profile positions along x: n_points evenly spaced from 0 to lx inclusive."""
        return np.linspace(0.0, self.params.container.lx, self.params.analysis.n_points)

    def heights(self):
        """Height-profile positions: from the floor to the container height, at about the x
        spacing (the nearest whole number of steps)."""
        box, n_points = self.params.container, self.params.analysis.n_points
        steps = max(1, round(box.height / (box.lx / (n_points - 1))))
        return np.linspace(0.0, box.height, steps + 1)

    def packing_spec(self):
        """The engine's PackingSpec for this case (the engine validates it again)."""
        from packbed import packing as eng

        p = self.params
        if isinstance(p.sizes, LogNormalSizesConfig):
            sizes = eng.LogNormalSizes(p.sizes.median_radius, p.sizes.sigma, p.sizes.r_min,
                                       p.sizes.r_max)
        else:
            sizes = eng.DiscreteSizes(radii=p.sizes.radii, volume_fractions=p.sizes.fractions)
        if isinstance(p.adhesion, HamakerAdhesionConfig):
            adhesion = eng.HamakerAdhesion(
                **{f.name: getattr(p.adhesion, f.name) for f in dataclasses.fields(p.adhesion)})
        else:
            adhesion = eng.ConstantAdhesion(k=p.adhesion.K, k_wall=p.adhesion.K_wall)
        box = eng.Box(lx=p.container.lx, ly=p.container.ly, height=p.container.height)
        return eng.PackingSpec(sizes=sizes, box=box, adhesion=adhesion, motion=p.motion,
                               max_spheres=p.stopping.max_spheres,
                               max_solid_volume=p.stopping.max_solid_volume,
                               max_overflows=p.stopping.max_overflows,
                               max_events_per_sphere=p.stopping.max_events_per_sphere,
                               max_memory=p.stopping.max_memory)


# ---------------------------------------------------------------------------------------------
# YAML loading: a SafeLoader that refuses duplicate keys and reads 1e-3 as a number.


class _Loader(yaml.SafeLoader):
    """YAML 1.1 reads '1e-3' as a string and keeps the last of duplicate keys: fix both."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                mark = key_node.start_mark
                raise ConfigError(f"duplicate key {_show(key)} at line {mark.line + 1}")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _read_yaml(text: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"invalid YAML{where}: {problem}") from None


# ---------------------------------------------------------------------------------------------
# Parsing: raw YAML -> validated partial trees (dicts) -> merged -> dataclasses.

_VARIANT = "__variant__"
# Keys that replace each other (both are only in AnalysisConfig): giving one drops the other.
_EXCLUSIVE = {"n_points": "dx", "dx": "n_points"}


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _unknown_key(path: str, key: Any, allowed: list[str]) -> ConfigError:
    same_letters = [name for name in allowed if name.lower() == str(key).lower()]
    close = same_letters or difflib.get_close_matches(str(key), allowed, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return ConfigError(f"{_join(path, str(key))}: unknown key{hint}; allowed keys: "
                       + ", ".join(allowed))


def _parse_leaf(f: dataclasses.Field, value: Any, path: str) -> Any:
    meta = f.metadata
    check = meta["check"]
    if isinstance(value, list) and (not meta["vector"] or any(isinstance(v, list)
                                                              for v in value)):
        if not meta["sweep"]:
            raise _bad(path, value, f"{check.allowed} (this parameter cannot be a list)")
        if not value:
            raise _bad(path, value, "a list of at least one value (each value gives a case)")
        return Sweep(tuple(check(v, f"{path}[{i}]") for i, v in enumerate(value)))
    return check(value, path)


def _parse_block(cls, raw: Any, path: str, variants: tuple[str, ...] = ()) -> dict:
    """Validate the keys and leaves of one mapping against cls; return only the keys given.

    variants: names of alternative blocks that may stand here instead (listed in errors)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if not isinstance(raw, dict):
        what = path or "the config"
        raise ConfigError(f"{what}: {_show(raw)} is not allowed: a mapping with the keys "
                          + ", ".join(fields))
    out: dict = {}
    for key, value in raw.items():
        if key not in fields:
            raise _unknown_key(path, key, [*fields, *variants])
        f = fields[key]
        other = _EXCLUSIVE.get(key)
        if other in raw and raw[other] is not None and value is not None:
            raise ConfigError(f"{_join(path, key)}: give either {key} or {other}, not both")
        out[key] = (_parse_variant_block(f, value, _join(path, key)) if "block" in f.metadata
                    else _parse_leaf(f, value, _join(path, key)))
    return out


def _parse_variant_block(f: dataclasses.Field, raw: Any, path: str) -> dict:
    variants = f.metadata["variants"]
    if isinstance(raw, dict):
        chosen = [name for name in variants if name in raw]
        if chosen:
            name = chosen[0]
            if len(raw) > 1:
                others = ", ".join(str(k) for k in raw if k != name)
                raise ConfigError(f"{path}: give either {name} or {others}, not both")
            return {_VARIANT: name, **_parse_block(variants[name], raw[name], _join(path, name))}
    out = _parse_block(f.metadata["block"], raw, path, tuple(variants))
    if variants:
        out[_VARIANT] = None
    return out


def _merge(base: dict, override: dict) -> dict:
    """Deep merge of validated partial trees; a block switching variant is replaced whole."""
    if override.get(_VARIANT) != base.get(_VARIANT):
        return dict(override)
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
        if key in _EXCLUSIVE and value is not None:
            out.pop(_EXCLUSIVE[key], None)
    return out


def _build(cls, tree: dict, path: str):
    """Make the dataclass cls from a merged partial tree; missing keys take their defaults."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in tree:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{_join(path, f.name)}: missing (required in {path})")
            continue
        value = tree[f.name]
        if "block" in f.metadata:
            variant = value.get(_VARIANT)
            sub = f.metadata["variants"][variant] if variant else f.metadata["block"]
            sub_path = _join(_join(path, f.name), variant) if variant else _join(path, f.name)
            value = _build(sub, value, sub_path)
        kwargs[f.name] = value
    return cls(**kwargs)


_TOP_ONLY = ("base_seed", "on_failure", "length_unit", "output", "cases")


def _parse_top(raw: Any) -> SweepConfig:
    if raw is None:
        raw = {}
    template_fields = {f.name for f in dataclasses.fields(CaseTemplate)}
    allowed = ["base_seed", "on_failure", "length_unit",
               *[f.name for f in dataclasses.fields(CaseTemplate)],
               "output", "cases"]
    if not isinstance(raw, dict):
        raise ConfigError(f"{_show(raw)} is not allowed: the config must be a mapping with the "
                          "keys " + ", ".join(allowed))
    for key in raw:
        if key not in template_fields and key not in _TOP_ONLY:
            raise _unknown_key("", key, allowed)
    top = {k: v for k, v in raw.items() if k in ("base_seed", "on_failure", "length_unit",
                                                  "output")}
    top_tree = _parse_block(SweepConfig, top, "") if top else {}
    base = _parse_block(CaseTemplate, {k: v for k, v in raw.items() if k in template_fields}, "")
    if "cases" in raw:
        entries = raw["cases"]
        if not isinstance(entries, list) or not entries:
            raise _bad("cases", entries, "a non-empty list of mappings, each overriding "
                       "keys of " + ", ".join(sorted(template_fields)))
        trees = [_merge(base, _parse_block(CaseTemplate, entry, f"cases[{i}]"))
                 for i, entry in enumerate(entries)]
        paths = [f"cases[{i}]" for i in range(len(entries))]
    else:
        trees, paths = [base], [""]
    templates = tuple(_build(CaseTemplate, t, p) for t, p in zip(trees, paths, strict=True))
    output = _build(OutputConfig, top_tree.get("output", {}), "output")
    kwargs = {"output": output, "cases": templates}
    for key in ("base_seed", "on_failure", "length_unit"):
        if key in top_tree:
            kwargs[key] = top_tree[key]
    return SweepConfig(**kwargs)


# ---------------------------------------------------------------------------------------------
# Expansion into cases, with the checks that involve several parameters.


def _find_sweeps(obj, path: str = "") -> list[tuple[str, Sweep]]:
    """Key paths and values of the Sweep leaves of obj, depth-first in field order."""
    found = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, Sweep):
            found.append((_join(path, f.name), value))
        elif dataclasses.is_dataclass(value):
            found.extend(_find_sweeps(value, _join(path, f.name)))
    return found


def _substitute(obj, values: dict[str, Any], path: str = ""):
    """Copy of obj with the leaves at the given key paths replaced."""
    changes = {}
    for f in dataclasses.fields(obj):
        p = _join(path, f.name)
        value = getattr(obj, f.name)
        if p in values:
            changes[f.name] = values[p]
        elif dataclasses.is_dataclass(value):
            changes[f.name] = _substitute(value, values, p)
    return dataclasses.replace(obj, **changes)


def _resolve(params: CaseTemplate) -> CaseTemplate:
    """Check what involves several parameters; turn dx into n_points."""
    box, sizes, analysis = params.container, params.sizes, params.analysis
    if isinstance(sizes, DiscreteSizesConfig):
        if len(sizes.fractions) != len(sizes.radii):
            raise _bad("sizes.fractions", list(sizes.fractions),
                       f"one fraction per radius (radii has {len(sizes.radii)})")
        repeated = sorted({r for r in sizes.radii if sizes.radii.count(r) > 1})
        if repeated:
            raise _bad("sizes.radii", list(sizes.radii),
                       f"distinct radii ({_show(repeated[0])} is given more than once: one size "
                       "fraction per radius, with the sum of its volume fractions)")
        total = math.fsum(sizes.fractions)
        if abs(total - 1.0) > 1e-9:
            raise _bad("sizes.fractions", list(sizes.fractions),
                       f"fractions that sum to 1 (they sum to {total:.12g})")
    if analysis.dx is not None:
        steps = box.lx / analysis.dx
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
            raise _bad("analysis.dx", analysis.dx,
                       f"a spacing that divides container.lx = {box.lx:g} into whole steps")
        analysis = dataclasses.replace(analysis, n_points=round(steps) + 1)
    if analysis.bin_width is not None:
        if analysis.kind != "slab":
            raise _bad("analysis.bin_width", analysis.bin_width,
                       "null unless analysis.kind is slab")
        if analysis.bin_width > box.lx:
            raise _bad("analysis.bin_width", analysis.bin_width,
                       f"a width up to container.lx = {box.lx:g}")
    for axis, limit, name in (("y", box.ly, "container.ly"), ("z", box.height, "container.height")):
        window = getattr(analysis.window, axis)
        if window is not None and window[1] > limit:
            raise _bad(f"analysis.window.{axis}", list(window),
                       f"a range inside [0, {name} = {limit:g}]")
    return dataclasses.replace(params, analysis=analysis)


def _check_measurable(params: CaseTemplate) -> None:
    """The default window must leave a core: every side longer than twice its margin."""
    box, sizes = params.container, params.sizes
    r_max = max(sizes.radii) if isinstance(sizes, DiscreteSizesConfig) else sizes.r_max
    margin = DEFAULT_MARGIN_DIAMETERS * 2.0 * r_max
    if min(box.lx, box.ly, box.height) <= 2.0 * margin:
        raise _bad("container", {"lx": box.lx, "ly": box.ly, "height": box.height},
                   f"every side longer than {2.0 * margin:g}: the bulk porosity is measured "
                   f"{DEFAULT_MARGIN_DIAMETERS:g} largest diameters ({margin:g}) clear of every "
                   "side wall and above the floor (or use smaller spheres)")


def _label(name: str, swept: tuple[tuple[str, Any], ...], index: int) -> str:
    parts = [f"{path.rsplit('.', 1)[-1]}={_show(list(v) if isinstance(v, tuple) else v)}"
             for path, v in swept]
    if name and parts:
        return f"{name}: " + ", ".join(parts)
    return name or ", ".join(parts) or f"case {index}"


def expand_cases(cfg: SweepConfig) -> list[Case]:
    """All cases of the sweep in order (their index is part of each packing's seed).

    Each template expands into the Cartesian product of its lists, the first listed parameter
    varying slowest. Every case is checked, including by the engine's own input validation.
    """
    cases: list[Case] = []
    labelled: dict[str, int] = {}
    for entry, template in enumerate(cfg.cases):
        sweeps = _find_sweeps(template)
        paths = [p for p, _ in sweeps]
        for combo in itertools.product(*(s.values for _, s in sweeps)):
            index = len(cases)
            swept = tuple(zip(paths, combo, strict=True))
            label = _label(template.name, swept, index)
            if label in labelled:
                # The label is how the output, the summary and plots tell the cases apart.
                where = f"cases[{entry}]" if len(cfg.cases) > 1 else "name"
                raise ConfigError(f"{where}: case {index} would be labelled {_show(label)}, as "
                                  f"case {labelled[label]} is: give the cases different names")
            labelled[label] = index
            try:
                params = _resolve(_substitute(template, dict(swept)))
                case = Case(index=index, label=label, params=params, swept=swept)
                case.packing_spec()
                _check_measurable(params)
            except (ConfigError, ValueError) as exc:
                where = f"case {index}" if label == f"case {index}" else f"case {index} ({label})"
                raise ConfigError(f"{where}: {exc}") from None
            cases.append(case)
    return cases


# ---------------------------------------------------------------------------------------------
# The built-in default, rendered from the dataclass defaults and their field docs.


def _yaml_scalar(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        text = repr(value)
        mantissa, _, exponent = text.partition("e")
        if exponent and "." not in mantissa:
            text = f"{mantissa}.0e{exponent}"
        return text
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_yaml_scalar(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"' if value == "" or not re.fullmatch(r"[A-Za-z][\w-]*", value) else value
    return str(value)


def _leaf_comment(f: dataclasses.Field) -> str:
    unit = f" [{f.metadata['unit']}]" if f.metadata["unit"] != "1" else ""
    return f"{f.metadata['doc']}{unit}"


def _render_block(obj_or_cls, indent: str) -> list[str]:
    """YAML lines of a block: values with their doc as comments, alternatives commented out."""
    lines = []
    for f in dataclasses.fields(obj_or_cls):
        if "block" in f.metadata:
            value = getattr(obj_or_cls, f.name)
            lines.append(f"{indent}{f.name}:  # {value.__doc__.splitlines()[0]}")
            lines.extend(_render_block(value, indent + "  "))
            for name, alternative in f.metadata["variants"].items():
                lines.append(f"{indent}  # or, instead of the keys above:")
                lines.append(f"{indent}  # {name}:  # {alternative.__doc__.splitlines()[0]}")
                lines.extend(_render_block(alternative, indent + "  #   "))
            continue
        if isinstance(obj_or_cls, type):
            value = f.default if f.default is not dataclasses.MISSING else f.metadata["example"]
        else:
            value = getattr(obj_or_cls, f.name)
        lines.append(f"{indent}{f.name}: {_yaml_scalar(value)}  # {_leaf_comment(f)}")
    return lines


_HEADER = """\
# packbed sweep configuration (print this with: python -m packbed.sweep --print-config).
#
# The built-in default is the paper's Fig. 2 case (Dyachenko & Dyachenko, Theor. Found. Chem. Eng.
# 50 (2016)): monodisperse spheres of radius 0.05 in the unit cube, no adhesion (K = 0, K_wall = 0),
# with enough replicas for a smooth mean profile in about a minute on 2 cores.
#
# Lengths are in the container's unit L (the paper scales by the container size: L = 1).
# Any parameter of the case blocks may be a list (radii and fractions: a list of lists, window
# ranges: a list of [lo, hi]): the cases are the Cartesian product of all lists, e.g.
#   adhesion: {K: [0, 0.2, 0.6, 1]}
# gives 4 cases. Keys left out take the values shown here; unknown keys are refused.
"""

_CASES_FOOTER = """\
# Instead of a product, an explicit list of cases (e.g. to pair radii with their fractions):
# each entry overrides keys of the case blocks above (and may contain lists itself), e.g.
# cases:
#   - {name: mono, adhesion: {K: 0.3}}
#   - {name: binary, sizes: {radii: [0.05, 0.005], fractions: [0.76, 0.24]}, adhesion: {K: 0.3}}
"""


def _render_default() -> str:
    sweep, template = SweepConfig(), CaseTemplate()
    top = {f.name: f for f in dataclasses.fields(SweepConfig)}
    lines = [f"{name}: {_yaml_scalar(getattr(sweep, name))}  # {_leaf_comment(top[name])}"
             for name in ("base_seed", "on_failure", "length_unit")]
    lines += _render_block(template, "")
    lines.append(f"output:  # {OutputConfig.__doc__.splitlines()[0]}")
    lines += _render_block(sweep.output, "  ")
    return _HEADER + "\n" + "\n".join(lines) + "\n\n" + _CASES_FOOTER


DEFAULT_CONFIG_YAML = _render_default()


def load_config(source: str | os.PathLike | None = None) -> SweepConfig:
    """Read, validate and expand-check a sweep config.

    source: a path (a PathLike, or a string ending in .yaml/.yml), YAML text, or None for the
    built-in default. Raises ConfigError with a one-line message naming where the problem is.
    """
    if source is None:
        text, name = DEFAULT_CONFIG_YAML, "<built-in default>"
    elif isinstance(source, os.PathLike) or (
            "\n" not in source and Path(source).suffix in (".yaml", ".yml")):
        path = Path(source)
        name = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ConfigError(f"{name}: config file not found") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{name}: cannot read the config file: {exc}") from None
    else:
        text, name = source, "<config text>"
    try:
        cfg = dataclasses.replace(_parse_top(_read_yaml(text)), text=text, source=name)
        expand_cases(cfg)
    except ConfigError as exc:
        raise ConfigError(f"{name}: {exc}") from None
    return cfg


def case_parameters(case: Case) -> list[tuple[str, Any, str]]:
    """(key path, value, unit) of every parameter of a case, mirroring the YAML structure."""
    out = []

    def walk(obj, path: str) -> None:
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            p = _join(path, f.name)
            if "block" in f.metadata:
                variant = next((name for name, cls in f.metadata["variants"].items()
                                if isinstance(value, cls)), None)
                walk(value, _join(p, variant) if variant else p)
            elif isinstance(value, AutoReplicasConfig):
                walk(value, _join(p, "auto"))
            else:
                out.append((p, value, f.metadata["unit"]))

    walk(case.params, "")
    return out


def _sha256(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()
# Parameters that refuse a packing but never change one: left out of the fingerprint, so that a
# sweep can be resumed with another limit.
_NOT_RESULTS = frozenset({"stopping.max_memory"})


def config_fingerprint(cfg: SweepConfig) -> str:
    """SHA-256 of everything that determines the results (not comments or formatting), so a
    resumed run can tell whether its checkpoints belong to the same sweep."""
    cases = [[c.index, c.label, [[p, v] for p, v, _ in case_parameters(c)
                                 if p not in _NOT_RESULTS]]
             for c in expand_cases(cfg)]
    top = {"base_seed": cfg.base_seed, "output": dataclasses.asdict(cfg.output), "cases": cases}
    if cfg.length_unit != DEFAULT_LENGTH_UNIT:  # the fingerprints of earlier configs stay
        top["length_unit"] = cfg.length_unit
    return _sha256(top)


def packing_fingerprints(cfg: SweepConfig) -> dict[str, Any]:
    """What the stored packings of a sweep depend on, without the number of replicas: the
    seed and output options ("sweep") and each case's index, label and parameters other than
    replicas ("cases", in case order). Packing (case c, replica r) is the same for any config
    with the same "sweep" and case c, so a resumed run may keep it when only the replicas
    changed or cases were appended."""
    cases = [_sha256([c.index, c.label, [[p, v] for p, v, _ in case_parameters(c)
                                         if p != "replicas" and not p.startswith("replicas.")]])
             for c in expand_cases(cfg)]
    return {"sweep": _sha256({"base_seed": cfg.base_seed,
                              "output": dataclasses.asdict(cfg.output)}),
            "cases": cases}
