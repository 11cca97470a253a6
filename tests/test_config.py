"""Sweep config: defaults in one place, Cartesian and explicit cases, strict one-line errors."""

import dataclasses

import pytest
import yaml

from packbed import packing as eng
from packbed.config import (
    DEFAULT_CONFIG_YAML,
    CaseTemplate,
    ConfigError,
    HamakerAdhesionConfig,
    LogNormalSizesConfig,
    SweepConfig,
    case_parameters,
    config_fingerprint,
    expand_cases,
    load_config,
)


def test_default_config_is_the_dataclass_defaults_and_the_papers_fig2_case():
    cfg = load_config()
    assert cfg == SweepConfig()
    assert load_config(DEFAULT_CONFIG_YAML) == cfg
    (case,) = expand_cases(cfg)
    p = case.params
    assert (p.box.lx, p.box.ly, p.box.height) == (1.0, 1.0, 1.0)
    assert p.sizes.radii == (0.05,)
    assert p.sizes.fractions == (1.0,)
    assert (p.adhesion.K, p.adhesion.K_wall) == (0.0, 0.0)
    assert case.replicas == CaseTemplate().replicas


def _commented_alternative(block: str, variant: str) -> str:
    """The commented-out `variant:` lines of --print-config, uncommented under `block:`."""
    lines = DEFAULT_CONFIG_YAML.splitlines()
    start = lines.index(next(line for line in lines if line.startswith(f"  # {variant}:")))
    body = []
    for line in lines[start + 1:]:
        if not line.startswith("  #   "):
            break
        body.append("    " + line[len("  #   "):])
    return f"{block}:\n  {variant}:\n" + "\n".join(body) + "\n"


def test_default_yaml_documents_every_key():
    """Every key line of --print-config carries a comment, and the commented-out alternatives
    are valid config once uncommented."""
    for line in DEFAULT_CONFIG_YAML.splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            assert "  # " in line, line
    hamaker = load_config(_commented_alternative("adhesion", "hamaker")).cases[0].adhesion
    assert isinstance(hamaker, HamakerAdhesionConfig)
    sizes = load_config(_commented_alternative("sizes", "lognormal")).cases[0].sizes
    assert isinstance(sizes, LogNormalSizesConfig)


def test_lists_give_the_cartesian_product_first_key_slowest():
    with pytest.raises(ConfigError, match=r"case 1 \(grid: radii=\[0.05\], fractions=\[0.76, "
                       r"0.24\]\): sizes\.fractions.*one fraction per radius"):
        load_config("""
name: grid
sizes:
  radii: [[0.05], [0.05, 0.005]]
  fractions: [[1.0], [0.76, 0.24]]
""")
    cfg = load_config("""
adhesion: {K: [0, 0.2, 0.6]}
box: {ly: [1.0, 0.7]}
""")
    cases = expand_cases(cfg)
    assert [c.index for c in cases] == list(range(6))
    assert [(c.params.box.ly, c.params.adhesion.K) for c in cases] == [
        (1.0, 0.0), (1.0, 0.2), (1.0, 0.6), (0.7, 0.0), (0.7, 0.2), (0.7, 0.6)]
    assert cases[1].label == "ly=1.0, K=0.2"
    assert cases[1].swept == (("box.ly", 1.0), ("adhesion.K", 0.2))


def test_explicit_cases_override_the_top_level_and_may_switch_variant():
    cfg = load_config("""
name: base
replicas: 7
adhesion: {K: [0, 0.3], K_wall: 1}
analysis: {dx: 0.002}
cases:
  - {name: mono}
  - {name: binary, replicas: 3, sizes: {radii: [0.05, 0.005], fractions: [0.76, 0.24]}}
  - name: physical
    adhesion: {hamaker: {hamaker_constant: 1e-19, separation: 4e-10, density: 2650,
                         length_scale: 1e-3}}
  - {name: coarse, analysis: {n_points: 11}}
""")
    cases = expand_cases(cfg)
    assert [c.label for c in cases] == ["mono: K=0.0", "mono: K=0.3", "binary: K=0.0",
                                        "binary: K=0.3", "physical", "coarse: K=0.0",
                                        "coarse: K=0.3"]
    assert [c.replicas for c in cases] == [7, 7, 3, 3, 7, 7, 7]
    assert cases[1].params.adhesion.K_wall == 1.0
    assert cases[2].params.sizes.fractions == (0.76, 0.24)
    assert isinstance(cases[4].params.adhesion, HamakerAdhesionConfig)
    assert cases[0].params.analysis.n_points == 501  # dx = 0.002 in lx = 1
    assert cases[5].params.analysis.n_points == 11  # n_points in a case replaces the base's dx
    assert cases[5].params.analysis.dx is None


def test_cases_map_onto_the_engine_dataclasses():
    cfg = load_config("""
box: {lx: 2.0, ly: 1.5, height: 0.8}
sizes: {lognormal: {median_radius: 0.02, sigma: 0.3, r_min: 0.01, r_max: 0.05}}
adhesion:
  hamaker: {hamaker_constant: 1.0e-19, separation: 4.0e-10, density: 2650,
            length_scale: 1.0e-3, wall: true}
stopping: {max_spheres: 1e4, max_solid_volume: 0.5}
""")
    (case,) = expand_cases(cfg)
    assert isinstance(case.params.sizes, LogNormalSizesConfig)
    spec = case.packing_spec()
    assert spec.box == eng.Box(2.0, 1.5, 0.8)
    assert spec.sizes == eng.LogNormalSizes(0.02, 0.3, 0.01, 0.05)
    assert spec.adhesion == eng.HamakerAdhesion(1e-19, 4e-10, 2650.0, 1e-3, 9.81, True)
    assert spec.max_spheres == 10_000
    assert isinstance(spec.max_spheres, int)
    assert spec.max_solid_volume == 0.5
    mono = expand_cases(load_config("adhesion: {K: 0.3, K_wall: 1}"))[0].packing_spec()
    assert mono.adhesion == eng.ConstantAdhesion(K=0.3, K_wall=1.0)


def test_parameters_carry_units_and_mirror_the_yaml():
    (case,) = expand_cases(load_config(
        "adhesion: {hamaker: {hamaker_constant: 1e-19, separation: 4e-10, density: 2650, "
        "length_scale: 1e-3}}"))
    params = {path: (value, unit) for path, value, unit in case_parameters(case)}
    assert params["adhesion.hamaker.hamaker_constant"] == (1e-19, "J")
    assert params["adhesion.hamaker.density"] == (2650.0, "kg/m3")
    assert params["box.lx"] == (1.0, "L")
    assert params["sizes.radii"] == ((0.05,), "L")
    assert params["stopping.max_solid_volume"] == (None, "L3")


def test_yaml_quirks_are_fixed():
    """PyYAML reads 1e-3 as a string and silently keeps the last of two equal keys."""
    cfg = load_config("adhesion: {K: 1e-1}\nstopping: {max_solid_volume: 5E-2}")
    assert cfg.cases[0].adhesion.K == 0.1
    assert cfg.cases[0].stopping.max_solid_volume == 0.05
    with pytest.raises(ConfigError, match="duplicate key 'K' at line 3"):
        load_config("adhesion:\n  K: 0.1\n  K: 0.2\n")


def test_fingerprint_ignores_formatting_but_not_values():
    a = load_config("# a comment\nadhesion: {K: [0, 0.3]}\n")
    b = load_config("adhesion:\n  K:\n    - 0.0\n    - 0.3\n")
    c = load_config("adhesion: {K: [0, 0.31]}\n")
    assert config_fingerprint(a) == config_fingerprint(b) != config_fingerprint(c)
    assert config_fingerprint(a) != config_fingerprint(dataclasses.replace(a, base_seed=1))


BAD_CONFIGS = [
    # (config text, substrings the one-line message must hold)
    ("adhesion: {k: 0.5}", ["adhesion.k", "unknown key", "did you mean K?",
                            "K, K_wall, classes, hamaker"]),
    ("replicas: three", ["replicas", "'three'", "an integer >= 1"]),
    ("adhesion: {K: 1.5}", ["adhesion.K", "1.5", "a number in [0, 1]"]),
    ("adhesion: {K: [0, 1.5]}", ["adhesion.K[1]", "1.5", "a number in [0, 1]"]),
    ("adhesion: {K: []}", ["adhesion.K", "[]", "at least one value"]),
    ("sizes: {radii: []}", ["sizes.radii", "[]", "a non-empty list of numbers > 0"]),
    ("adhesion: {K: true}", ["adhesion.K", "true", "a number"]),
    ("sizes: {radii: [0.05, -0.1], fractions: [0.5, 0.5]}", ["sizes.radii[1]", "-0.1", "> 0"]),
    ("sizes: {radii: [0.05, 0.005], fractions: [0.7, 0.2]}",
     ["case 0", "sizes.fractions", "sum to 1", "0.9"]),
    ("sizes: {radii: [0.01, 0.01], fractions: [0.5, 0.5]}",
     ["case 0", "sizes.radii", "[0.01, 0.01]", "distinct radii", "0.01 is given more than once"]),
    ("sizes: {radii: [[0.02, 0.01], [0.01, 0.01]], fractions: [0.5, 0.5]}",
     ["case 1", "sizes.radii", "[0.01, 0.01]", "distinct radii"]),
    ("sizes: {radii: [0.6]}", ["case 0", "sizes.radii", "0.6", "fit in the box"]),
    ("sizes: {radii: [0.1]}", ["case 0", "box", "lx: 1.0", "longer than 1.2"]),
    ("sizes: {radii: [0.05], lognormal: {}}", ["sizes", "either lognormal or radii"]),
    ("adhesion: {hamaker: {hamaker_constant: 1e-19}}",
     ["adhesion.hamaker.separation", "missing"]),
    ("adhesion: {K: 0.2, hamaker: {}}", ["adhesion", "either hamaker or K"]),
    ("analysis: {dx: 0.003}", ["analysis.dx", "0.003", "divides box.lx"]),
    ("analysis: {dx: 0.002, n_points: 11}", ["analysis", "either dx or n_points"]),
    ("analysis: {kind: voxel}", ["analysis.kind", "'voxel'", "one of plane, slab"]),
    ("analysis: {bin_width: 0.01}", ["analysis.bin_width", "kind is slab"]),
    ("analysis: {window: {y: [0.8, 0.2]}}", ["analysis.window.y", "[0.8, 0.2]", "lo < hi"]),
    ("analysis: {window: {z: [0.2, 1.2]}}", ["analysis.window.z", "box.height"]),
    ("base_seed: -1", ["base_seed", "-1", "an integer >= 0"]),
    ("replicas: [2, 3]", ["replicas", "cannot be a list"]),
    ("output: {save_particles: yes please}", ["output.save_particles", "true or false"]),
    ("cases: []", ["cases", "a non-empty list"]),
    ("cases: [{name: a, adhesion: {K: 2}}]", ["cases[0].adhesion.K", "2", "[0, 1]"]),
    ("cases: [{base_seed: 3}]", ["cases[0].base_seed", "unknown key"]),
    ("cases: [{name: a}, {name: b}, {name: a, adhesion: {K: 0.3}}]",
     ["cases[2]", "case 2 would be labelled 'a', as case 0 is", "different names"]),
    ("name: m\ncases: [{adhesion: {K: 0.1}}, {adhesion: {K: 0.2}}]",
     ["cases[1]", "case 1 would be labelled 'm', as case 0 is"]),
    ("name: m\nadhesion: {K: [0.1, 0.1]}",
     ["adhesion.K: [0.1, 0.1] repeats 0.1: cases 0 and 1 would be the same case", "replicas"]),
    ("box: 1.0", ["box", "1.0", "a mapping with the keys lx, ly, height"]),
    ("- 1\n- 2", ["the config must be a mapping"]),
    ("container: {lx: 2}", ["container", "renamed to box", "write box: instead"]),
    ("cases: [{container: {lx: 2}}]", ["cases[0].container", "renamed to box"]),
    ("adhesion: {K: [0.1", ["invalid YAML", "line 1"]),
]


@pytest.mark.parametrize(("text", "expected"), BAD_CONFIGS)
def test_bad_config_gives_one_line_naming_the_key_value_and_choices(text, expected):
    with pytest.raises(ConfigError) as info:
        load_config(text)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("<config text>: ")
    for part in expected:
        assert part in message, (part, message)


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.yaml: config file not found$"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="cannot read the config file"):
        load_config(tmp_path)  # a directory
    path = tmp_path / "ok.yaml"
    path.write_text("replicas: 3\n")
    cfg = load_config(str(path))
    assert cfg.source == str(path)
    assert cfg.text == "replicas: 3\n"
    assert cfg.cases[0].replicas == 3


def test_every_schema_leaf_has_doc_unit_and_check():
    def leaves(cls):
        for f in dataclasses.fields(cls):
            if "block" in f.metadata:
                yield from leaves(f.metadata["block"])
                for variant in f.metadata["variants"].values():
                    yield from leaves(variant)
            else:
                yield f

    for f in leaves(CaseTemplate):
        assert f.metadata["doc"], f.name
        assert f.metadata["unit"], f.name
        assert callable(f.metadata["check"]), f.name
    assert yaml.safe_load(DEFAULT_CONFIG_YAML)["replicas"] == CaseTemplate().replicas


def test_unnamed_case_entries_need_no_unique_name():
    """Only names are compared: entries without one are labelled by their own values."""
    cases = expand_cases(load_config("cases: [{adhesion: {K: 0.1}}, {adhesion: {K: 0.2}}, "
                                     "{name: a}, {name: b}]"))
    assert [c.params.name for c in cases] == ["", "", "a", "b"]


def test_a_box_too_small_for_a_bulk_window_is_refused_with_the_rule():
    """r = 0.05: the bulk core is 3 largest diameters (0.3) clear of each side wall, the floor
    and the bed's top, so every side must exceed 0.6; the message names the box and the rule."""
    with pytest.raises(ConfigError) as refused:
        load_config("sizes: {radii: [0.05]}\nbox: {lx: 0.5, ly: 1.0, height: 1.0}")
    text = str(refused.value)
    assert "case 0: box: {lx: 0.5, ly: 1.0, height: 1.0} is not allowed" in text
    assert "every side longer than 0.6" in text
    assert "each side must exceed twice that" in text
    load_config("sizes: {radii: [0.05]}\nbox: {lx: 0.61, ly: 0.61, height: 0.61}")
