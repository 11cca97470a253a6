"""The parameter tree: every dataclass field carries its doc, unit, default and check.

The engine's dataclasses (packbed.packing) and the config-only ones (packbed.config) declare
their fields with param() and block(); the YAML schema and --print-config, packbed.pack's flags
and the parameters stored in both output files are read from this metadata, so a parameter is
named, defaulted, documented and checked in one place. A check takes (value, key path), returns
the normalised value or raises ParameterError, and says what it allows in its .allowed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from typing import Any

import numpy as np

# The default of a parameter that has none: it must be given.
REQUIRED = dataclasses.MISSING


class ParameterError(ValueError):
    """A value a parameter does not allow; one line naming the key path, the value and what is
    allowed."""


def show(value: Any) -> str:
    """A value as a user writes it in YAML, shortened to fit a one-line message."""
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show(v) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {show(v)}" for k, v in value.items()) + "}"
    elif isinstance(value, (np.integer, np.floating)):
        text = repr(value.item())
    else:
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def bad(path: str, value: Any, allowed: str) -> ParameterError:
    """The error of a value at a key path, saying what is allowed there."""
    return ParameterError(f"{path}: {show(value)} is not allowed: {allowed}")


def is_number(value: Any) -> bool:
    """A real number, Python's or numpy's (not a boolean)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


# ---------------------------------------------------------------------------------------------
# Checks


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False):
    """Check for a finite number in [lo, hi] (or (lo, hi] with lo_open); returns a float."""
    if lo is None:
        allowed = "a number"
    elif hi is None:
        allowed = f"a number {'>' if lo_open else '>='} {lo:g}"
    else:
        allowed = f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]"

    def check(value, path):
        if not is_number(value) or not math.isfinite(value):
            raise bad(path, value, allowed)
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise bad(path, value, allowed)
        if hi is not None and value > hi:
            raise bad(path, value, allowed)
        return float(value)

    check.allowed = allowed
    return check


def integer(lo: int):
    """Check for an integer >= lo (an integral float such as 1e6 is accepted); returns an int."""
    allowed = f"an integer >= {lo}"

    def check(value, path):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < lo:
            raise bad(path, value, allowed)
        return int(value)

    check.allowed = allowed
    return check


def optional(inner):
    """Allow null (None) besides what inner allows."""

    def check(value, path):
        if value is None:
            return None
        try:
            return inner(value, path)
        except ParameterError:
            raise bad(path, value, f"{inner.allowed} or null") from None

    check.allowed = f"{inner.allowed} or null"
    return check


def choice(*options: str):
    """Check for one of the given strings."""
    allowed = "one of " + ", ".join(options)

    def check(value, path):
        if not isinstance(value, str) or value not in options:
            raise bad(path, value, allowed)
        return value

    check.allowed = allowed
    return check


def boolean(value, path):
    """Check for true or false."""
    if not isinstance(value, (bool, np.bool_)):
        raise bad(path, value, boolean.allowed)
    return bool(value)


boolean.allowed = "true or false"


def text(value, path):
    """Check for a string."""
    if not isinstance(value, str):
        raise bad(path, value, text.allowed)
    return value


text.allowed = "a string"


def vector(element, *, length: int | None = None, what: str = "values"):
    """Check for a list of values each accepted by element (exactly `length` if given); returns
    a tuple."""
    allowed = f"a list of {length} {what}" if length else f"a non-empty list of {what}"

    def check(value, path):
        if not isinstance(value, (list, tuple)) or not value or (length and len(value) != length):
            raise bad(path, value, allowed)
        return tuple(element(v, f"{path}[{i}]") for i, v in enumerate(value))

    check.allowed = allowed
    return check


# ---------------------------------------------------------------------------------------------
# Fields


def param(default, doc: str, check, *, unit: str = "1", sweep: bool = True, vector: bool = False,
          example=None, group: str | None = None):
    """A leaf of the tree: default (REQUIRED: none), a one-line doc, its check and unit (1: none).

    sweep: whether a config may give a list of values (one case each); vector: the value itself
    is a list; example: the value --print-config shows for a required leaf; group: the YAML
    block the leaf is listed in when its dataclass has no block of its own (stopping)."""
    meta = {"doc": doc, "check": check, "unit": unit, "sweep": sweep, "vector": vector,
            "example": example, "group": group}
    if default is REQUIRED:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def block(cls, doc: str, *, variants: dict | None = None, default_factory=None,
          when: tuple[str, Any] | None = None):
    """A nested dataclass of the tree (default: cls()); variants name the dataclasses that may
    stand instead, each under its own key (sizes: {lognormal: ...}). when = (leaf, value): the
    block applies only while that sibling leaf has that value (the inertial model's parameters,
    motion: inertial); otherwise it is left out of the stored parameters and fingerprints."""
    meta = {"doc": doc, "block": cls, "variants": variants or {}, "when": when}
    return dataclasses.field(default_factory=default_factory or cls, metadata=meta)


def is_block(f: dataclasses.Field) -> bool:
    return "block" in f.metadata


def applies(obj, f: dataclasses.Field) -> bool:
    """Whether field f of the dataclass obj applies: always, but for a block declared with
    when = (leaf, value) only while obj's leaf has that value."""
    when = f.metadata.get("when")
    return when is None or getattr(obj, when[0]) == when[1]


def default_of(f: dataclasses.Field):
    """A field's default (REQUIRED if it has none)."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


def check_leaves(obj, path: str) -> None:
    """Run the check of every leaf of the dataclass obj (in __post_init__) and store the
    normalised values; path is the key path of obj in the tree (errors name path.leaf)."""
    for f in dataclasses.fields(obj):
        if is_block(f):
            continue
        where = f"{f.metadata['group']}.{f.name}" if f.metadata["group"] else f.name
        value = f.metadata["check"](getattr(obj, f.name), f"{path}.{where}" if path else where)
        object.__setattr__(obj, f.name, value)


def check_block(obj, name: str, value) -> None:
    """Refuse a block field holding a value that is none of its dataclasses."""
    f = next(f for f in dataclasses.fields(obj) if f.name == name)
    allowed = (f.metadata["block"], *f.metadata["variants"].values())
    if not isinstance(value, allowed):
        raise bad(name, value, "a " + " or a ".join(c.__name__ for c in allowed))


def variant_of(f: dataclasses.Field, value) -> str | None:
    """The variant name under which value stands in block field f (None: the block itself)."""
    return next((name for name, cls in f.metadata["variants"].items()
                 if isinstance(value, cls)), None)


def leaf_path(path: str, f: dataclasses.Field) -> str:
    """Key path of leaf f in a block at path (with its group, if any)."""
    parts = [p for p in (path, f.metadata["group"], f.name) if p]
    return ".".join(parts)


def parameters(obj, path: str = "") -> Iterator[tuple[str, Any, str]]:
    """(key path, value, unit) of every leaf of the dataclass obj, depth-first in field order,
    with the variant name in the path of a block that holds a variant (adhesion.hamaker.density);
    a block that does not apply (params.applies) is left out."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if not applies(obj, f):
            continue
        if is_block(f):
            variant = variant_of(f, value)
            sub = ".".join(p for p in (path, f.name, variant) if p)
            yield from parameters(value, sub)
        elif "doc" in f.metadata:
            yield leaf_path(path, f), value, f.metadata["unit"]


def leaves(cls, path: str = "") -> Iterator[tuple[str, dataclasses.Field]]:
    """(key path, field) of every leaf of the dataclass cls and of all its variants."""
    for f in dataclasses.fields(cls):
        if is_block(f):
            sub = f"{path}.{f.name}" if path else f.name
            yield from leaves(f.metadata["block"], sub)
            for name, variant in f.metadata["variants"].items():
                yield from leaves(variant, f"{sub}.{name}")
        elif "doc" in f.metadata:
            yield leaf_path(path, f), f
