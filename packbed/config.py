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
import itertools
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml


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


def _block(cls, doc: str, *, variants: dict | None = None):
    """A nested mapping of parameters; variants name alternative dataclasses (a one-of block)."""
    return field(default_factory=cls, metadata={"doc": doc, "block": cls, "variants": variants or {}})


# ---------------------------------------------------------------------------------------------
# The schema. Lengths are in the container's unit L (the paper: the container size, so L = 1).

_REQUIRED = dataclasses.MISSING


@dataclass(frozen=True)
class ContainerConfig:
    """Rectangular box [0, lx] x [0, ly] with its floor at z = 0, filled up to height."""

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
    """Truncated log-normal radii by volume (the mass median and the standard deviation of ln r)."""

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
    """Adhesion coefficients (eq. 3 of the paper): 0 never sticks, 1 sticks at the first touch."""

    K: float = _param(0.0, "sphere-sphere adhesion coefficient", _number(0.0, 1.0))
    K_wall: float = _param(0.0, "sphere-wall adhesion coefficient", _number(0.0, 1.0))


@dataclass(frozen=True)
class HamakerAdhesionConfig:
    """K from eq. (2): van der Waals force A r* / (6 H0^2) against the weight of the sphere."""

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


@dataclass(frozen=True)
class WindowConfig:
    """Measuring window of the profiles (null: the profile module's default, away from floor/top)."""

    y: tuple[float, float] | None = _param(None, "[lo, hi] range of y", _optional(_range_pair),
                                           unit="L", vector=True)
    z: tuple[float, float] | None = _param(None, "[lo, hi] range of z", _optional(_range_pair),
                                           unit="L", vector=True)


@dataclass(frozen=True)
class AnalysisConfig:
    """Porosity profile along x: resolution, plane or slab average, window, folding."""

    n_points: int | None = _param(1001, "profile points from x = 0 to lx (or give dx instead)",
                                  _optional(_integer(2)))
    dx: float | None = _param(None, "profile spacing (must divide lx; replaces n_points)",
                              _optional(_number(0.0, lo_open=True)), unit="L")
    kind: str = _param("plane", "plane: porosity of the plane x = const; slab: of a slab of "
                       "width bin_width", _choice("plane", "slab"))
    bin_width: float | None = _param(None, "slab width for kind: slab (null: the spacing)",
                                     _optional(_number(0.0, lo_open=True)), unit="L")
    window: WindowConfig = _block(WindowConfig, "measuring window")
    fold: bool = _param(True, "also store the average of both walls vs distance from the nearer",
                        _boolean)


@dataclass(frozen=True)
class OutputConfig:
    """What goes into the results file besides the profiles."""

    save_particles: bool = _param(False, "store every packing's spheres (large!)", _boolean,
                                  sweep=False)


@dataclass(frozen=True)
class CaseTemplate:
    """One case, or with Sweep leaves a family of cases: everything that defines its packings."""

    name: str = _param("", "label of the case(s) in the output", _text, sweep=False)
    replicas: int = _param(1000, "independent packings per case", _integer(1), sweep=False)
    container: ContainerConfig = _block(ContainerConfig, "container")
    sizes: DiscreteSizesConfig | LogNormalSizesConfig = _block(
        DiscreteSizesConfig, "sphere sizes", variants={"lognormal": LogNormalSizesConfig})
    adhesion: ConstantAdhesionConfig | HamakerAdhesionConfig = _block(
        ConstantAdhesionConfig, "adhesion", variants={"hamaker": HamakerAdhesionConfig})
    stopping: StoppingConfig = _block(StoppingConfig, "stop conditions")
    analysis: AnalysisConfig = _block(AnalysisConfig, "profiles")


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: the seed, the output options and the case templates to expand."""

    base_seed: int = _param(2016, "packing (case c, replica r) uses SeedSequence([base_seed, c, r])",
                            _integer(0), sweep=False)
    output: OutputConfig = _block(OutputConfig, "output")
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
    def replicas(self) -> int:
        return self.params.replicas

    def positions(self):
        """Profile positions along x: n_points evenly spaced from 0 to lx inclusive."""
        import numpy as np

        return np.linspace(0.0, self.params.container.lx, self.params.analysis.n_points)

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
        return eng.PackingSpec(sizes=sizes, box=box, adhesion=adhesion,
                               max_spheres=p.stopping.max_spheres,
                               max_solid_volume=p.stopping.max_solid_volume)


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


def _read_yaml(text: str, source: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{source}: invalid YAML{where}: {problem}") from None


# ---------------------------------------------------------------------------------------------
# Parsing: raw YAML -> validated partial trees (dicts) -> merged -> dataclasses.

_VARIANT = "__variant__"
# Keys that replace each other (both are only in AnalysisConfig): giving one drops the other.
_EXCLUSIVE = {"n_points": "dx", "dx": "n_points"}


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _unknown_key(path: str, key: Any, allowed: list[str]) -> ConfigError:
    close = difflib.get_close_matches(str(key), allowed, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return ConfigError(f"{_join(path, str(key))}: unknown key{hint}; allowed keys: "
                       + ", ".join(allowed))


def _parse_leaf(f: dataclasses.Field, value: Any, path: str) -> Any:
    meta = f.metadata
    check = meta["check"]
    if isinstance(value, list):
        is_sweep = not meta["vector"] or any(isinstance(v, list) for v in value)
        if is_sweep or not value:
            if not meta["sweep"]:
                raise _bad(path, value, f"{check.allowed} (this parameter cannot be a list)")
            if not value:
                raise _bad(path, value, "an empty list: give at least one value")
            if is_sweep:
                return Sweep(tuple(check(v, f"{path}[{i}]") for i, v in enumerate(value)))
    return check(value, path)


def _parse_block(cls, raw: Any, path: str) -> dict:
    """Validate the keys and leaves of one mapping against cls; return only the keys given."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if not isinstance(raw, dict):
        what = "the config" if not path else path
        raise ConfigError(f"{what}: {_show(raw)} is not allowed: a mapping with the keys "
                          + ", ".join(fields))
    out: dict = {}
    for key, value in raw.items():
        if key not in fields:
            raise _unknown_key(path, key, list(fields))
        f = fields[key]
        other = _EXCLUSIVE.get(key)
        if other in raw:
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
    out = _parse_block(f.metadata["block"], raw, path)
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
        if key in _EXCLUSIVE:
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


_TOP_ONLY = ("base_seed", "output", "cases")


def _parse_top(raw: Any, source: str) -> SweepConfig:
    if raw is None:
        raw = {}
    template_fields = {f.name for f in dataclasses.fields(CaseTemplate)}
    allowed = ["base_seed", *[f.name for f in dataclasses.fields(CaseTemplate)], "output",
               "cases"]
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: {_show(raw)} is not allowed: the config must be a mapping "
                          "with the keys " + ", ".join(allowed))
    for key in raw:
        if key not in template_fields and key not in _TOP_ONLY:
            raise _unknown_key("", key, allowed)
    top = {k: v for k, v in raw.items() if k in ("base_seed", "output")}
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
    if "base_seed" in top_tree:
        kwargs["base_seed"] = top_tree["base_seed"]
    return SweepConfig(**kwargs)
