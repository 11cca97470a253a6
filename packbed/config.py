"""Sweep configuration: strict YAML mapped onto frozen dataclasses, and its expansion into cases.

The parameters of a packing are the engine's own tree (packbed.packing, fields declared with
packbed.params): the case blocks box, sizes, adhesion, stopping and motion are templates made
from those dataclasses (same names, defaults, docs, units and checks), and Case.packing_spec
builds the engine's PackingSpec from them field by field. The config-only blocks below (replicas,
analysis, output, ...) declare their fields the same way. The built-in config text
(DEFAULT_CONFIG_YAML, printed by ``--print-config``) is rendered from the tree. Any sweepable
parameter may be given as a list; the cases are the Cartesian product of all lists (or an
explicit ``cases:`` list of overrides). Every error is a ConfigError whose one-line message names
the key path, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from packbed import packing as eng
from packbed import params as tree
from packbed.params import REQUIRED, ParameterError, block, param, show
from packbed.profiles import DEFAULT_MARGIN_DIAMETERS
from packbed.radial import RADIAL_KINDS


class ConfigError(Exception):
    """A configuration that cannot be run; the message is one line and names the key path."""


@dataclass(frozen=True)
class Sweep:
    """The alternative values of one parameter given as a list: one case per value."""

    values: tuple


def _bad(path: str, value: Any, allowed: str) -> ConfigError:
    return ConfigError(f"{path}: {show(value)} is not allowed: {allowed}")


# ---------------------------------------------------------------------------------------------
# Checks of config-only leaves (the general ones are in packbed.params).

# The length unit's name when the config gives none: L, the container's unit.
DEFAULT_LENGTH_UNIT = "L"


def _unit_name(value, path):
    """A unit name for labels: 1 to 16 characters, no spaces (mm, um, m, L)."""
    if not isinstance(value, str) or not 0 < len(value) <= 16 or any(c.isspace() for c in value):
        raise tree.bad(path, value, _unit_name.allowed)
    return value


_unit_name.allowed = "a unit name of 1 to 16 characters without spaces, e.g. mm"


def _range_pair(value, path):
    """A [lo, hi] pair of non-negative numbers with lo < hi."""
    lo, hi = tree.vector(tree.number(0.0), length=2, what="numbers")(value, path)
    if not lo < hi:
        raise tree.bad(path, value, "[lo, hi] with lo < hi")
    return (lo, hi)


_range_pair.allowed = "a list [lo, hi] of numbers >= 0 with lo < hi"


# ---------------------------------------------------------------------------------------------
# The case blocks of the engine's tree, as templates whose leaves may hold a Sweep. Lengths are
# in the container's unit L (the paper: the container size, so L = 1).


def _template(cls, name: str, fields: list[dataclasses.Field], doc: str):
    """A frozen dataclass with the given engine leaves (name, default, metadata) that checks
    nothing itself: its leaves are checked as parsed, and may hold a Sweep of values. engine:
    the dataclass it stands for (None for a group of PackingSpec leaves)."""
    specs = []
    for f in fields:
        if f.default is dataclasses.MISSING:
            specs.append((f.name, Any, dataclasses.field(metadata=f.metadata)))
        else:
            specs.append((f.name, Any, dataclasses.field(default=f.default, metadata=f.metadata)))
    made = dataclasses.make_dataclass(name, specs, frozen=True, kw_only=True,
                                      namespace={"engine": cls, "__module__": __name__})
    made.__doc__ = doc
    return made


# The template of each block dataclass of PackingSpec and of its variants.
_TEMPLATES: dict[type, type] = {
    cls: _template(cls, f"{cls.__name__}Config", list(dataclasses.fields(cls)),
                   cls.__doc__.splitlines()[0])
    for f in dataclasses.fields(eng.PackingSpec) if tree.is_block(f)
    for cls in (f.metadata["block"], *f.metadata["variants"].values())
}
BoxConfig = _TEMPLATES[eng.Box]
DiscreteSizesConfig = _TEMPLATES[eng.DiscreteSizes]
LogNormalSizesConfig = _TEMPLATES[eng.LogNormalSizes]
ConstantAdhesionConfig = _TEMPLATES[eng.ConstantAdhesion]
HamakerAdhesionConfig = _TEMPLATES[eng.HamakerAdhesion]

# Blocks of PackingSpec leaves listed together in YAML (a leaf's metadata "group"), with the
# doc --print-config shows.
_GROUP_DOCS = {"stopping": "Extra stop conditions besides a full bed (null: not used)."}
_GROUPS = {group: _template(None, f"{group.capitalize()}Config",
                            [f for f in dataclasses.fields(eng.PackingSpec)
                             if f.metadata.get("group") == group], doc)
           for group, doc in _GROUP_DOCS.items()}
StoppingConfig = _GROUPS["stopping"]


@dataclass(frozen=True)
class WindowConfig:
    """Measuring window (null: y 3 diameters clear of the y walls, z the steady range)."""

    y: tuple[float, float] | None = param(None, "[lo, hi] range of y", tree.optional(_range_pair),
                                          unit="L", vector=True)
    z: tuple[float, float] | None = param(None, "[lo, hi] range of z", tree.optional(_range_pair),
                                          unit="L", vector=True)


@dataclass(frozen=True)
class AnalysisConfig:
    """Porosity profile along x: resolution, plane or slab average, window, folding."""

    n_points: int = param(1001, "profile points from x = 0 to lx (or give dx instead)",
                          tree.integer(2))
    dx: float | None = param(None, "profile spacing (must divide lx; replaces n_points)",
                             tree.optional(tree.number(0.0, lo_open=True)), unit="L")
    kind: str = param("plane", "plane: porosity of the plane x = const; slab: of a slab of "
                      "width bin_width", tree.choice("plane", "slab"))
    bin_width: float | None = param(None, "slab width for kind: slab (null: the spacing)",
                                    tree.optional(tree.number(0.0, lo_open=True)), unit="L")
    window: WindowConfig = block(WindowConfig, "measuring window")
    fold: bool = param(True, "also store the average of both walls vs distance from the nearer",
                       tree.boolean)


@dataclass(frozen=True)
class RadialAnalysisConfig:
    """Tube: radial porosity profile against the distance from the wall, and the window's mean."""

    spacing: float = param(0.02, "profile spacing from the wall (0) towards the axis, in largest "
                           "diameters d", tree.number(0.0, lo_open=True), unit="d")
    kind: str = param("surface", "surface: porosity of the coaxial cylinder at that distance; "
                      "shell: of a coaxial shell of width bin_width centred on it",
                      tree.choice(*RADIAL_KINDS))
    bin_width: float | None = param(None, "shell width for kind: shell (null: the spacing)",
                                    tree.optional(tree.number(0.0, lo_open=True)), unit="d")
    z: tuple[float, float] | None = param(None, "[lo, hi] height range of the window (null: "
                                          f"{DEFAULT_MARGIN_DIAMETERS:g} largest diameters "
                                          "above the floor to twice that below box.tube.height)",
                                          tree.optional(_range_pair), unit="L", vector=True)


@dataclass(frozen=True)
class OutputConfig:
    """What goes into the results file besides the profiles."""

    save_particles: bool = param(False, "store every packing's spheres (large!)", tree.boolean,
                                 sweep=False)


@dataclass(frozen=True)
class AutoReplicasConfig:
    """replicas: {auto: ...}: packings in batches until the standard error reaches a target."""

    target_se: float = param(REQUIRED, "standard error to reach (of the bulk porosity, or of "
                             "every point of the x profile; a tube's: of its window porosity, "
                             "or of every point of its radial profile but the innermost d)",
                             tree.number(0.0, lo_open=True),
                             sweep=False, example=0.001)
    quantity: str = param("bulk", "bulk: the bulk porosity (a tube's window porosity); profile: "
                          "every point of the x profile (of a tube's radial profile, but those "
                          "within one largest diameter of the axis); both",
                          tree.choice("bulk", "profile", "both"), sweep=False)
    min: int = param(8, "packings before the first decision", tree.integer(2), sweep=False)
    max: int = param(2000, "packings at most (the target may not be reached)", tree.integer(2),
                     sweep=False)
    batch: int = param(8, "packings added per decision (a multiple of the ranks keeps "
                       "them busy)", tree.integer(1), sweep=False)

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
            raise tree.bad(path, value, _replicas.allowed)
        inner = _join(path, "auto")
        auto = _build(AutoReplicasConfig, _parse_block(AutoReplicasConfig, value["auto"], inner),
                      inner)
        if auto.min > auto.max:
            raise _bad(_join(inner, "min"), auto.min, f"at most max = {auto.max}")
        return auto
    try:
        return tree.integer(1)(value, path)
    except ParameterError:
        raise tree.bad(path, value, _replicas.allowed) from None


_replicas.allowed = (
    "an integer >= 1, or {auto: {target_se: SE, quantity: bulk|profile|both, "
    + ", ".join(f"{name}: {getattr(AutoReplicasConfig, name)}" for name in ("min", "max", "batch"))
    + "}}")




# The order of the case blocks, which is the order in which their lists are expanded (the first
# varying slowest) and so fixes the case indices and seeds of a config; a PackingSpec field or
# group not listed comes after these, in declaration order.
_CASE_ORDER = ("motion", "box", "sizes", "adhesion", "stopping", "inertial")


def _case_template():
    """CaseTemplate: name and replicas, the entries of PackingSpec (a block's template, a
    group's block or a leaf) in _CASE_ORDER, then analysis."""
    entries: dict[str, tuple] = {}
    for f in dataclasses.fields(eng.PackingSpec):
        group = f.metadata.get("group")
        if group:
            entries[group] = block(_GROUPS[group], group)
        elif tree.is_block(f):
            entries[f.name] = block(_TEMPLATES[f.metadata["block"]], f.metadata["doc"],
                                    variants={k: _TEMPLATES[v]
                                              for k, v in f.metadata["variants"].items()},
                                    when=f.metadata["when"])
        else:
            entries[f.name] = dataclasses.field(default=f.default, metadata=f.metadata)
    keys = [k for k in _CASE_ORDER if k in entries] + [k for k in entries if k not in _CASE_ORDER]
    specs = [
        ("name", str, param("", "label of the case(s) in the output", tree.text, sweep=False)),
        ("replicas", Any, param(2000, "independent packings per case, or {auto: {target_se: "
                                "0.001}} (README)", _replicas, sweep=False)),
        *[(k, Any, entries[k]) for k in keys],
        ("analysis", Any, block(AnalysisConfig, "profiles",
                                variants={"radial": RadialAnalysisConfig})),
    ]
    made = dataclasses.make_dataclass("CaseTemplate", specs, frozen=True,
                                      namespace={"__module__": __name__})
    made.__doc__ = ("One case, or with Sweep leaves a family of cases: everything that defines "
                    "its packings.")
    return made


CaseTemplate = _case_template()


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: the seed, the output options and the case templates to expand."""

    base_seed: int = param(2016, "packing (case c, replica r) is seeded by "
                           "SeedSequence([base_seed, c, r])", tree.integer(0), sweep=False)
    length_unit: str = param(DEFAULT_LENGTH_UNIT, "name of the length unit L, e.g. mm: "
                             "labels, summary and units in the results file", _unit_name,
                             sweep=False)
    on_failure: str = param("abort", "a packing the engine cannot build or that fails check(): "
                            "abort ends the sweep; record stores its seed, error and last "
                            "position in the results file and leaves it out of the statistics",
                            tree.choice("abort", "record"), sweep=False)
    output: OutputConfig = block(OutputConfig, "output")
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

    @property
    def container(self) -> str:
        """The kind of the case's container (packbed.container.Container.kind): box or tube."""
        return self.params.box.engine.kind

    @property
    def tube(self) -> bool:
        """Whether the case's container is a tube (box: {tube: ...}): its analysis is radial."""
        return is_tube(self.params.box)

    def positions(self):
        """Profile positions along x: n_points evenly spaced from 0 to lx inclusive (a box)."""
        return np.linspace(0.0, self.params.box.lx, self.params.analysis.n_points)

    def diameter(self) -> float:
        """The largest sphere diameter d, the unit of the radial profile's distances."""
        return 2.0 * self.packing_spec().sizes.max_radius

    def tube_window(self) -> tuple[float, float]:
        """A tube's window (z0, z1): analysis.radial.z, or from one margin (DEFAULT_MARGIN_DIAMETERS
        largest diameters) above the floor to two below the tube's height (the bed's top lies a
        little below that height, and its loose top reaches a margin below the bed's top: one
        margin only would always take it in)."""
        z = self.params.analysis.z
        if z is not None:
            return (float(z[0]), float(z[1]))
        margin = DEFAULT_MARGIN_DIAMETERS * self.diameter()
        return (margin, self.params.box.height - 2.0 * margin)

    def tube_radius(self) -> float:
        """A tube's radius in largest diameters, R / d: the axis's distance from the wall."""
        return 0.5 * self.params.box.diameter / self.diameter()

    def wall_distances(self):
        """Radial profile positions of a tube, in largest diameters: 0 (the wall), spacing, ...
        up to the last whole step not past the axis (R / d)."""
        radius_d = self.tube_radius()
        spacing = self.params.analysis.spacing
        steps = int(np.floor(radius_d / spacing * (1.0 + 1e-12)))
        return np.minimum(np.arange(steps + 1) * spacing, radius_d)

    def heights(self):
        """Height-profile positions: from the floor to the container height, at about the x
        spacing (a tube: the radial spacing; the nearest whole number of steps)."""
        box = self.params.box
        if self.tube:
            step = self.params.analysis.spacing * self.diameter()
        else:
            step = box.lx / (self.params.analysis.n_points - 1)
        steps = max(1, round(box.height / step))
        return np.linspace(0.0, box.height, steps + 1)

    def packing_spec(self) -> eng.PackingSpec:
        """The engine's PackingSpec for this case, field by field (the engine checks it again)."""
        kwargs = {}
        for f in dataclasses.fields(eng.PackingSpec):
            group = f.metadata.get("group")
            value = getattr(getattr(self.params, group) if group else self.params, f.name)
            if tree.is_block(f):
                value = value.engine(**{g.name: getattr(value, g.name)
                                        for g in dataclasses.fields(value)})
            kwargs[f.name] = value
        return eng.PackingSpec(**kwargs)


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
                raise ConfigError(f"duplicate key {show(key)} at line {mark.line + 1}")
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
# Case keys of earlier versions, refused with their new name.
_RENAMED = {"container": "box"}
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


def _refuse_renamed(path: str, key: Any) -> None:
    """Refuse a case key of an earlier version, naming its new name."""
    if key in _RENAMED:
        raise ConfigError(f"{_join(path, key)}: renamed to {_RENAMED[key]} in packbed 0.3.0 "
                          f"(the same keys inside): write {_RENAMED[key]}: instead")


def _parse_leaf(f: dataclasses.Field, value: Any, path: str) -> Any:
    try:
        return _check_leaf(f, value, path)
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


def _check_leaf(f: dataclasses.Field, value: Any, path: str) -> Any:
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
        raise ConfigError(f"{what}: {show(raw)} is not allowed: a mapping with the keys "
                          + ", ".join(fields))
    out: dict = {}
    for key, value in raw.items():
        if cls is CaseTemplate:
            _refuse_renamed(path, key)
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


def _build(cls, given: dict, path: str):
    """Make the dataclass cls from a merged partial tree; missing keys take their defaults."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in given:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{_join(path, f.name)}: missing (required in {path})")
            continue
        value = given[f.name]
        if "block" in f.metadata:
            variant = value.get(_VARIANT)
            sub = f.metadata["variants"][variant] if variant else f.metadata["block"]
            sub_path = _join(_join(path, f.name), variant) if variant else _join(path, f.name)
            value = _build(sub, value, sub_path)
        kwargs[f.name] = value
    return cls(**kwargs)


_TOP_ONLY = ("base_seed", "on_failure", "length_unit", "output", "cases")


def _given_leaves(tree: dict, path: str):
    """(key path, value) of every leaf given in a validated partial tree, in order."""
    for key, value in tree.items():
        if key == _VARIANT:
            continue
        if isinstance(value, dict):
            yield from _given_leaves(value, _join(path, key))
        else:
            yield _join(path, key), value


def _refuse_box_analysis(tree: dict, where: str) -> None:
    """A tube's case tree that gives a key of the box's analysis block is refused by name, even
    at its default value (a tube takes analysis: {radial: ...}; _resolve_tube sees only the
    built values)."""
    if tree.get("box", {}).get(_VARIANT) != "tube":
        return
    analysis = tree.get("analysis", {})
    if analysis.get(_VARIANT) is not None:
        return
    for path, value in _given_leaves(analysis, "analysis"):
        if isinstance(value, Sweep):
            value = value.values[0]
        shown = list(value) if isinstance(value, tuple) else value
        case = f" (in {where}, a tube)" if where else ""
        raise ConfigError(f"{path}: {show(shown)} is not allowed{case}: a key of the box's "
                          f"profile along x, not for a tube, whose analysis keys are "
                          f"{_RADIAL_KEYS}")


def _parse_top(raw: Any) -> SweepConfig:
    if raw is None:
        raw = {}
    template_fields = {f.name for f in dataclasses.fields(CaseTemplate)}
    allowed = ["base_seed", "on_failure", "length_unit",
               *[f.name for f in dataclasses.fields(CaseTemplate)],
               "output", "cases"]
    if not isinstance(raw, dict):
        raise ConfigError(f"{show(raw)} is not allowed: the config must be a mapping with the "
                          "keys " + ", ".join(allowed))
    for key in raw:
        _refuse_renamed("", key)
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
    for t, p in zip(trees, paths, strict=True):
        _refuse_box_analysis(t, p)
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


def is_tube(box) -> bool:
    """Whether a case's box block is the tube variant (box: {tube: {diameter, height}})."""
    return box.engine.kind == "tube"


_RADIAL_KEYS = ", ".join(f"analysis.radial.{f.name}"
                         for f in dataclasses.fields(RadialAnalysisConfig))


def _changed(obj, default, path: str):
    """(key path, value, default) of every leaf of obj that differs from default's."""
    for f in dataclasses.fields(obj):
        value, base = getattr(obj, f.name), getattr(default, f.name)
        if dataclasses.is_dataclass(value):
            yield from _changed(value, base, _join(path, f.name))
        elif value != base:
            yield _join(path, f.name), value, base


def _resolve_tube(params: CaseTemplate) -> CaseTemplate:
    """A tube's analysis: the radial block (the box's keys at their defaults stand for it at
    its defaults; a box key set is refused), checked against the tube."""
    box, analysis = params.box, params.analysis
    if isinstance(analysis, AnalysisConfig):
        for path, value, default in _changed(analysis, AnalysisConfig(), "analysis"):
            raise _bad(path, list(value) if isinstance(value, tuple) else value,
                       f"{show(default)} for a tube (a key of the box's profile along x); a "
                       f"tube's analysis keys are {_RADIAL_KEYS}")
        analysis = RadialAnalysisConfig()
    if analysis.bin_width is not None and analysis.kind != "shell":
        raise _bad("analysis.radial.bin_width", analysis.bin_width,
                   "null unless analysis.radial.kind is shell")
    if analysis.z is not None and analysis.z[1] > box.height:
        raise _bad("analysis.radial.z", list(analysis.z),
                   f"a range inside [0, box.tube.height = {box.height:g}]")
    return dataclasses.replace(params, analysis=analysis)


def _resolve(params: CaseTemplate) -> CaseTemplate:
    """Check what involves several parameters; turn dx into n_points."""
    box, analysis = params.box, params.analysis
    if is_tube(box):
        return _resolve_tube(params)
    if isinstance(analysis, RadialAnalysisConfig):
        raise _bad("analysis.radial", dataclasses.asdict(analysis),
                   "for a tube only (box: {tube: ...}); a box's analysis takes the keys "
                   + ", ".join(f"analysis.{f.name}" for f in dataclasses.fields(AnalysisConfig)))
    if analysis.dx is not None:
        steps = box.lx / analysis.dx
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
            raise _bad("analysis.dx", analysis.dx,
                       f"a spacing that divides box.lx = {box.lx:g} into whole steps")
        analysis = dataclasses.replace(analysis, n_points=round(steps) + 1)
    if analysis.bin_width is not None:
        if analysis.kind != "slab":
            raise _bad("analysis.bin_width", analysis.bin_width,
                       "null unless analysis.kind is slab")
        if analysis.bin_width > box.lx:
            raise _bad("analysis.bin_width", analysis.bin_width,
                       f"a width up to box.lx = {box.lx:g}")
    for axis, limit, name in (("y", box.ly, "box.ly"), ("z", box.height, "box.height")):
        window = getattr(analysis.window, axis)
        if window is not None and window[1] > limit:
            raise _bad(f"analysis.window.{axis}", list(window),
                       f"a range inside [0, {name} = {limit:g}]")
    return dataclasses.replace(params, analysis=analysis)


def _check_measurable(case: Case) -> None:
    """The default window must leave a core: every side longer than twice its margin (a tube:
    its height, and the radial grid must fit in its radius)."""
    spec = case.packing_spec()
    box = spec.box
    margin = DEFAULT_MARGIN_DIAMETERS * 2.0 * spec.sizes.max_radius
    if case.tube:
        analysis = case.params.analysis
        radius_d = case.tube_radius()
        for key in ("spacing", "bin_width"):
            value = getattr(analysis, key)
            if value is not None and value > radius_d:
                raise _bad(f"analysis.radial.{key}", value,
                           f"at most the tube's radius in largest diameters, "
                           f"box.tube.diameter / 2 / d = {radius_d:g}")
        z0, z1 = case.tube_window()
        d = case.diameter()
        if analysis.z is None and z1 - z0 < d * (1.0 - 1e-9):
            raise _bad("box.tube.height", box.height,
                       f"a height of at least {3.0 * margin + d:g}: the default window runs "
                       f"from {DEFAULT_MARGIN_DIAMETERS:g} largest diameters ({margin:g}) above "
                       "the floor to twice that below the top, and must be one largest "
                       f"diameter ({d:g}) high at least (or give analysis.radial.z, or use "
                       "smaller spheres)")
        return
    if min(box.lx, box.ly, box.height) <= 2.0 * margin:
        raise _bad("box", {"lx": box.lx, "ly": box.ly, "height": box.height},
                   f"every side longer than {2.0 * margin:g}: the bulk porosity is measured "
                   f"{DEFAULT_MARGIN_DIAMETERS:g} largest diameters ({margin:g}) clear of each "
                   "side wall, above the floor and below the bed's top, so each side must "
                   "exceed twice that (or use smaller spheres)")


def _label(name: str, swept: tuple[tuple[str, Any], ...], index: int) -> str:
    parts = [f"{path.rsplit('.', 1)[-1]}={show(list(v) if isinstance(v, tuple) else v)}"
             for path, v in swept]
    if name and parts:
        return f"{name}: " + ", ".join(parts)
    return name or ", ".join(parts) or f"case {index}"


def _repeated_value(sweeps) -> tuple[str, list, Any] | None:
    """The first swept list that holds a value twice: (key path, its values, the value)."""
    for path, sweep in sweeps:
        values = [list(v) if isinstance(v, tuple) else v for v in sweep.values]
        for k, value in enumerate(values):
            if value in values[:k]:
                return path, values, value
    return None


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
                repeated = _repeated_value(sweeps)
                if repeated is not None:
                    path, values, value = repeated
                    raise ConfigError(f"{path}: {show(values)} repeats {show(value)}: cases "
                                      f"{labelled[label]} and {index} would be the same case "
                                      "(give each value once; for more packings of it, raise "
                                      "replicas)")
                where = f"cases[{entry}]" if len(cfg.cases) > 1 else "name"
                raise ConfigError(f"{where}: case {index} would be labelled {show(label)}, as "
                                  f"case {labelled[label]} is: give the cases different names")
            labelled[label] = index
            try:
                params = _resolve(_substitute(template, dict(swept)))
                case = Case(index=index, label=label, params=params, swept=swept)
                _check_measurable(case)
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
    """(key path, value, unit) of every parameter of a case, mirroring the YAML structure: the
    packing's are the names of params.parameters(case.packing_spec()), as both files store them."""
    out = []

    def walk(obj, path: str) -> None:
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            p = _join(path, f.name)
            if not tree.applies(obj, f):
                continue
            if tree.is_block(f):
                variant = tree.variant_of(f, value)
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


def _fingerprinted(cfg: SweepConfig) -> dict[str, Any]:
    """Everything that determines the results (not comments or formatting), as JSON values:
    what config_fingerprint hashes."""
    cases = [[c.index, c.label, [[p, v] for p, v, _ in case_parameters(c)
                                 if p not in _NOT_RESULTS]]
             for c in expand_cases(cfg)]
    top = {"base_seed": cfg.base_seed, "output": dataclasses.asdict(cfg.output), "cases": cases}
    if cfg.length_unit != DEFAULT_LENGTH_UNIT:  # the fingerprints of earlier configs stay
        top["length_unit"] = cfg.length_unit
    return json.loads(json.dumps(top))


def config_fingerprint(cfg: SweepConfig) -> str:
    """SHA-256 of everything that determines the results (not comments or formatting), so a
    resumed run can tell whether its checkpoints belong to the same sweep."""
    return _sha256(_fingerprinted(cfg))


def fingerprinted_parameters(cfg: SweepConfig) -> dict[str, Any]:
    """What config_fingerprint hashes, flat: "base_seed", "output.<key>", "length_unit" and
    "case <i>.<key path>" (with "case <i>.label") to their values; a checkpoint manifest keeps
    it, so that a refused --resume can name what changed."""
    top = _fingerprinted(cfg)
    flat = {"base_seed": top["base_seed"], "length_unit": top.get("length_unit",
                                                                    DEFAULT_LENGTH_UNIT)}
    flat.update({f"output.{k}": v for k, v in top["output"].items()})
    for index, label, params in top["cases"]:
        flat[f"case {index}.label"] = label
        flat.update({f"case {index}.{p}": v for p, v in params})
    return flat


def parameter_differences(stored: dict[str, Any] | None, cfg: SweepConfig,
                          most: int = 6) -> str:
    """The parameters in which cfg differs from stored (fingerprinted_parameters of another
    config), as "key: old -> new" in one line, at most ``most`` of them and a count of the rest;
    says so when stored is unknown (a manifest of an earlier packbed)."""
    if stored is None:
        return "which parameters differ is not recorded (checkpoints of an earlier packbed)"
    now = fingerprinted_parameters(cfg)
    changed = [f"{key}: {_shown(stored, key)} -> {_shown(now, key)}"
               for key in sorted(set(stored) | set(now), key=_case_order)
               if (key in stored, stored.get(key)) != (key in now, now.get(key))]
    rest = f" (and {len(changed) - most} more)" if len(changed) > most else ""
    return "; ".join(changed[:most]) + rest


def _shown(parameters: dict[str, Any], key: str) -> str:
    return json.dumps(parameters[key]) if key in parameters else "(absent)"


def _case_order(key: str) -> tuple:
    """Sort keys with the cases in their numeric order, after the sweep-wide keys."""
    if key.startswith("case "):
        index, _, rest = key[5:].partition(".")
        return (1, int(index), rest)
    return (0, 0, key)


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
