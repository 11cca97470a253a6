"""The registry of per-packing quantities against what the code computes, writes and documents;
--resume refusing a store of other quantities; the lazy results reader."""

import json
import re
from pathlib import Path

import h5py
import numpy as np
import pytest

from packbed import analysis, campaign, io, plot, quantities, sweep
from packbed.config import expand_cases, load_config
from packbed.io import CheckpointStore, open_results, read_results

DOC = Path(__file__).resolve().parents[1] / "docs" / "output-format.md"

# A monodisperse case with fold, and a hamaker mixture (class and case-wide arrays).
CONFIG = """\
name: q
replicas: 2
analysis: {n_points: 21}
output: {save_particles: true}
cases:
  - {name: mono, adhesion: {K: 0.3}}
  - {name: ham, sizes: {radii: [0.05, 0.025], fractions: [0.7, 0.3]},
     adhesion: {hamaker: {hamaker_constant: 6.5e-20, separation: 4.0e-10, density: 2500,
                          length_scale: 1.0e-2, wall: true}}}
"""
# Datasets of a case group that are no quantity: dimension scales and the band edges.
SCALES = {"replica", "x", "distance", "z", "z_band", "z_band_edges", "wall"}


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    directory = tmp_path_factory.mktemp("quantities")
    config = directory / "q.yaml"
    config.write_text(CONFIG)
    out = directory / "q.h5"
    assert sweep.main([str(config), "-o", str(out), "-q"]) == sweep.EXIT_OK
    return out


@pytest.mark.parametrize("which", [0, 1])
def test_analyse_returns_the_registered_packing_quantities(which):
    cfg = load_config(CONFIG)
    case = expand_cases(cfg)[which]
    arrays = campaign.build_and_analyse(cfg, case, 0)[1]
    expected = list(quantities.of_stage("packing", mixture=which == 1, motion="quasistatic",
                                        container="box"))
    assert list(arrays) == [q.name for q in expected] == list(analysis.result_names(case))
    for q in expected:
        value = np.asarray(arrays[q.name])
        assert value.dtype == np.dtype(q.dtype), q.name
        assert value.ndim == len(q.axes), q.name


def test_every_case_dataset_is_registered_with_its_unit_description_and_scale(results):
    with h5py.File(results, "r") as f:
        for index, mixture in ((0, False), (1, True)):
            g = f[f"case_{index:03d}"]
            seen = set()
            for group in (g, g["timing"]):
                for name, ds in group.items():
                    if not isinstance(ds, h5py.Dataset) or name in SCALES:
                        continue
                    base = re.sub(r"_(mean|se|n)$", "", name)
                    q = quantities.quantity(base if base != name and base in
                                            quantities.QUANTITIES else name)
                    seen.add(q.name)
                    assert q.in_results, name
                    assert mixture or not q.mixtures_only, name
                    assert q.for_motion("quasistatic"), name
                    unit = "1" if name.endswith("_n") and q.name != name else q.unit
                    assert ds.attrs["units"] == unit, name
                    if q.name == name:
                        assert ds.attrs["description"] == q.description
                    per_packing = q.name == name and q.stage != "case"
                    if per_packing:
                        assert [s.name for s in ds.dims[0].values()] == [g["replica"].name]
                    if ds.ndim == 0:
                        continue
                    scale = quantities.scaled_axis(q.name)
                    last = [s.name.rsplit("/", 1)[-1] for s in ds.dims[ds.ndim - 1].values()]
                    if scale is not None:
                        assert last == [{"band": "z_band"}.get(scale, scale)], name
                    else:
                        assert last == (["replica"] if per_packing and ds.ndim == 1 else []), name
            wanted = {q.name for q in quantities.QUANTITIES.values()
                      if q.in_results and (mixture or not q.mixtures_only)
                      and (mixture or q.stage != "case") and q.for_motion("quasistatic")
                      and q.for_container("box")}
            assert seen == wanted
            summarised = {n[:-len("_mean")] for n in g if n.endswith("_mean")}
            assert summarised == {n for n in quantities.summarized() if n in wanted}


# A small inertial bed (the default box and spheres: about 900) and its quasi-static twin.
MOTION_CONFIG = """\
name: m
replicas: 2
analysis: {n_points: 11}
cases:
  - {name: inertial, motion: inertial}
  - {name: quasistatic}
"""


def test_a_sweep_stores_the_counters_of_each_packings_motion_model(tmp_path):
    """Each packing's engine counters go into the results file as the registered n_<counter>
    datasets of its motion model (the inertial ones only under motion: inertial, the
    quasi-static model's own only under it), equal to the rebuilt packing's Packing.counters."""
    config = tmp_path / "m.yaml"
    config.write_text(MOTION_CONFIG)
    out = tmp_path / "m.h5"
    assert sweep.main([str(config), "-o", str(out), "-q"]) == sweep.EXIT_OK
    cfg = load_config(MOTION_CONFIG)
    counters = {q.name: q for q in quantities.QUANTITIES.values() if q.counter}
    with h5py.File(out, "r") as f:
        for case in expand_cases(cfg):
            motion = case.params.motion
            g = f[f"case_{case.index:03d}"]
            stored = {name for name in g if name in counters}
            assert stored == {n for n, q in counters.items() if q.for_motion(motion)}
            assert ("n_impacts" in stored) == (motion == "inertial")
            for replica in range(2):
                packing = campaign.build_and_analyse(cfg, case, replica)[0]
                assert set(packing.counters) >= {counters[n].counter for n in stored}
                for name in stored:
                    assert g[name][replica] == packing.counters[counters[name].counter], name
                    assert g[name].attrs["units"] == "1"
                    assert g[name].attrs["description"] == counters[name].description
            if motion == "inertial":
                assert (g["n_impacts"][:] > 0).all()
                assert (g["n_events"][:] > 0).all()


def test_the_documented_table_is_the_registrys():
    text = DOC.read_text(encoding="utf-8")
    block = re.search(r"<!-- quantities: begin.*?-->\n(.*?)<!-- quantities: end -->", text,
                      re.DOTALL)
    assert block is not None, "docs/output-format.md lost its table of quantities"
    assert block.group(1) == quantities.markdown_table(), (
        "docs/output-format.md is out of date: python scripts/quantities_table.py --write")
    for name in quantities.QUANTITIES:
        assert f"`{name}`" in block.group(1)


def test_the_manifest_records_the_checkpoint_quantities(tmp_path):
    store = CheckpointStore(tmp_path / "s.partial")
    store.create({"packbed_version": "x"})
    assert store.read_manifest()["quantities"] == quantities.checkpoint_signature()
    signature = quantities.checkpoint_signature()
    assert quantities.signature_differences(json.loads(json.dumps(signature))) is None
    del signature["bed_top"]
    signature["porosity_z"]["unit"] = "L"
    signature["old"] = {"unit": "1", "dtype": "f8", "axes": []}
    assert quantities.signature_differences(signature) == (
        "missing: bed_top; no longer computed: old; changed unit, dtype or axes: porosity_z")
    assert "earlier packbed" in quantities.signature_differences(None)


@pytest.mark.parametrize("edit", ["unit", "missing", "absent"])
def test_resume_refuses_a_store_of_other_quantities_before_computing(tmp_path, capsys,
                                                                     monkeypatch, edit):
    config = tmp_path / "q.yaml"
    config.write_text(CONFIG.replace("replicas: 2", "replicas: 1"))
    out = tmp_path / "q.h5"
    stop = tmp_path / "stop"
    stop.touch()  # stops as the tasks begin: a store with its manifest and no packings
    assert sweep.main([str(config), "-o", str(out), "-q", "--stop-file", str(stop)]) == (
        sweep.EXIT_INTERRUPTED)
    store = CheckpointStore.for_output(out)
    manifest = store.read_manifest()
    if edit == "unit":
        manifest["quantities"]["solid_volume"]["unit"] = "L2"
    elif edit == "missing":
        del manifest["quantities"]["porosity_z"]
    else:
        del manifest["quantities"]
    store.write_manifest(manifest)
    capsys.readouterr()

    def build_and_analyse(*args, **kwargs):
        raise AssertionError("computed before the store was refused")

    monkeypatch.setattr(campaign, "build_and_analyse", build_and_analyse)
    assert sweep.main([str(config), "-o", str(out), "--resume"]) == sweep.EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "other quantities than this packbed computes" in err[0]
    assert {"unit": "solid_volume", "missing": "missing: porosity_z",
            "absent": "earlier packbed"}[edit] in err[0]


def test_the_lazy_reader_reads_only_what_is_asked(results, monkeypatch):
    read = []
    real = io._value

    def value(ds):
        read.append(ds.name)
        return real(ds)

    monkeypatch.setattr(io, "_value", value)
    with open_results(results) as data:
        assert "/case_000/particles/r000000/centers" in data
        assert "/case_000/particles@attrs" in data
        assert "/case_000/nothing" not in data
        assert "/case_000/porosity@attrs" not in data
        assert not read  # membership reads nothing
        assert data["/case_000/porosity_mean"].shape == (21,)
        assert read == ["/case_000/porosity_mean"]
        names = list(data)
    assert read == ["/case_000/porosity_mean"]  # listing reads nothing either
    full = read_results(results)
    assert list(full) == names
    np.testing.assert_array_equal(full["/case_001/class_fraction_mean"],
                                  open_results(results)["/case_001/class_fraction_mean"])


def test_plot_and_summary_never_load_the_particles(results, monkeypatch):
    pytest.importorskip("matplotlib")
    read = []
    real = io._value

    def value(ds):
        read.append(ds.name)
        return real(ds)

    monkeypatch.setattr(io, "_value", value)
    plot.profile_figure(results)
    plot.height_figure(results, cases=[1], by_class=True)
    cases = expand_cases(load_config(CONFIG))
    with open_results(results) as data:
        lines = sweep.summary_lines(data, cases)
    assert any("bulk porosity" in line for line in lines)
    assert read
    assert not any("/particles/" in name for name in read)
    plot.section_figure(results, case=1, replica=1)
    assert any(name.startswith("/case_001/particles/r000001/") for name in read)
