"""One parameter tree: every leaf documented, one name per quantity in the config, the pack
options and both files, and no default of the engine written a second time."""

import ast
import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from packbed import packing as eng
from packbed import params as tree
from packbed.config import (
    DEFAULT_CONFIG_YAML,
    CaseTemplate,
    case_parameters,
    expand_cases,
    load_config,
)
from packbed.io import write_packing
from packbed.pack import _parser, spec_options

PACKAGE = Path(__file__).resolve().parents[1] / "packbed"
ENGINE = (eng.PackingSpec, eng.Box, eng.DiscreteSizes, eng.LogNormalSizes, eng.ConstantAdhesion,
          eng.HamakerAdhesion)


def _yaml_paths(node, path=""):
    """Key paths of the leaves of a parsed YAML mapping."""
    for key, value in node.items():
        sub = f"{path}.{key}" if path else key
        if isinstance(value, dict):
            yield from _yaml_paths(value, sub)
        else:
            yield sub


def _h5_paths(group):
    out = []
    group.visititems(lambda name, obj: out.append(name.replace("/", "."))
                     if isinstance(obj, h5py.Dataset) else None)
    return out


@pytest.mark.parametrize("cls", ENGINE, ids=lambda c: c.__name__)
def test_every_engine_field_has_doc_unit_default_and_check(cls):
    for f in dataclasses.fields(cls):
        if tree.is_block(f):
            assert f.metadata["doc"], f.name
            assert dataclasses.is_dataclass(f.metadata["block"]), f.name
            assert isinstance(tree.default_of(f), f.metadata["block"]), f.name
            continue
        meta = f.metadata
        assert meta["doc"], f.name
        assert meta["unit"], f.name
        assert callable(meta["check"]), f.name
        assert meta["check"].allowed, f.name
        default = tree.default_of(f)
        if default is tree.REQUIRED:
            assert meta["example"] is not None, f"{f.name}: required, with no example"
            default = meta["example"]
        # The default (or example) passes its own check unchanged.
        assert meta["check"](default, f.name) == default, f.name


def test_checks_refuse_with_the_key_path_the_value_and_what_is_allowed():
    with pytest.raises(tree.ParameterError, match=r"^box\.ly: -1\.0 is not allowed: a number > 0$"):
        eng.Box(ly=-1.0)
    with pytest.raises(ValueError, match=r"^stopping\.max_overflows: 1\.5 is not allowed: "):
        eng.PackingSpec(max_overflows=1.5)
    assert eng.PackingSpec(max_spheres=np.int64(7), max_memory="1 kB").max_memory == 1000


def test_print_config_pack_options_and_both_files_use_the_same_names(tmp_path):
    spec_paths = [path for path, _ in tree.leaves(eng.PackingSpec)]
    # --print-config: the same key paths (the variants' are commented out).
    printed = set(_yaml_paths(yaml.safe_load(DEFAULT_CONFIG_YAML)))
    variant_names = {name for f in dataclasses.fields(eng.PackingSpec) if tree.is_block(f)
                     for name in f.metadata["variants"]}
    defaults = [p for p in spec_paths if not set(p.split(".")[1:-1]) & variant_names]
    assert set(defaults) <= printed
    for path in set(spec_paths) - set(defaults):
        assert f"  #   {path.rsplit('.', 1)[-1]}: " in DEFAULT_CONFIG_YAML, path
    # pack --help: an option per leaf of the default blocks, named by it, one per variant.
    parser = _parser()
    helps = {action.option_strings[0]: action.help for action in parser._actions}
    options = {option: path for option, path, _ in spec_options()}
    for path in defaults:
        option = "--" + path.rsplit(".", 1)[-1].replace("_", "-")
        assert options[option] == path
        assert helps[option].startswith(f"{path}: "), helps[option]
        default = next(f for p, f in tree.leaves(eng.PackingSpec) if p == path).default
        assert helps[option].endswith(f"(default {tree.show(default)})"), helps[option]
    assert options.keys() <= helps.keys()
    assert options["--lognormal"] == "sizes.lognormal"
    assert options["--hamaker"] == "adhesion.hamaker"
    assert options["--tube"] == "box.tube"
    # The results file's case parameters and the packing file's parameters/ group.
    cfg = load_config("adhesion: {hamaker: {hamaker_constant: 1e-19, separation: 4e-10, "
                      "density: 2650, length_scale: 1e-3}}\nstopping: {max_spheres: 20}\n")
    (case,) = expand_cases(cfg)
    spec = case.packing_spec()
    stored = list(tree.parameters(spec))
    in_results = {p: (v, u) for p, v, u in case_parameters(case)}
    assert {p: (v, u) for p, v, u in stored}.items() <= in_results.items()
    packing = eng.build_packing(spec, np.random.default_rng(0))
    path = write_packing(tmp_path / "bed.h5", packing)
    with h5py.File(path) as f:
        assert sorted(_h5_paths(f["parameters"])) == sorted(p for p, _, _ in stored)
        assert f["parameters/adhesion/hamaker/density"].attrs["units"] == "kg/m3"
    assert {p for p, _, _ in stored} <= set(spec_paths)


def test_config_templates_are_the_engine_fields():
    """The case blocks carry the engine's own field metadata (one declaration)."""
    template = CaseTemplate()
    for f in dataclasses.fields(eng.PackingSpec):
        group = f.metadata.get("group")
        holder = getattr(template, group) if group else template
        if tree.is_block(f):
            block = getattr(holder, f.name)
            assert block.engine is f.metadata["block"]
            for g, h in zip(dataclasses.fields(block), dataclasses.fields(block.engine),
                            strict=True):
                assert (g.name, g.metadata, g.default) == (h.name, h.metadata, h.default)
        else:
            leaf = next(g for g in dataclasses.fields(holder) if g.name == f.name)
            assert (leaf.metadata, leaf.default) == (f.metadata, f.default)
    assert expand_cases(load_config())[0].packing_spec() == eng.PackingSpec()


def _number_defaults() -> set[float]:
    """The engine's defaults that are numbers other than 0 and 1 (which mean many things)."""
    values = set()
    for cls in ENGINE:
        for f in dataclasses.fields(cls):
            default = tree.default_of(f)
            for v in (default if isinstance(default, tuple) else (default,)):
                if tree.is_number(v) and v not in (0, 1):
                    values.add(v)
    return values


def test_no_engine_default_is_written_again_in_the_layers_that_read_the_tree():
    """config, pack, io, sweep and plot write none of the engine's numeric defaults (0.05,
    9.81, 10000) as a literal: they read them from the tree."""
    values = _number_defaults()
    assert {0.05, 9.81, eng.PackingSpec.max_events_per_sphere} <= values
    for module in ("config", "pack", "io", "sweep", "plot"):
        source = (PACKAGE / f"{module}.py").read_text(encoding="utf-8")
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Constant) and tree.is_number(node.value):
                assert node.value not in values, (
                    f"packbed/{module}.py line {node.lineno}: {node.value} is a default of the "
                    "engine's tree")
