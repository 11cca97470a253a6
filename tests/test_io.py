"""Files: packing HDF5 + XDMF, the results file (atomic, never overwritten), checkpoints."""

import json
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from packbed import __version__
from packbed.io import (
    RUN_DEPENDENT,
    CaseData,
    CheckpointStore,
    OutputExistsError,
    read_packing,
    read_results,
    result_differences,
    write_packing,
    write_results,
)
from packbed.packing import Box, DiscreteSizes, PackingSpec, build_packing


@pytest.fixture(scope="module")
def packing():
    spec = PackingSpec(DiscreteSizes((0.1, 0.05), (0.5, 0.5)), box=Box(1.0, 0.8, 0.6),
                       max_spheres=40)
    return build_packing(spec, np.random.default_rng(np.random.SeedSequence([1, 2, 3])))


def test_write_packing_round_trip_and_attributes(tmp_path, packing):
    path = write_packing(tmp_path / "bed.h5", packing, command="pack --seed 3",
                         attrs={"seed": [1, 2, 3]})
    data = read_packing(path)
    for name in ("centers", "radii", "size_class", "status", "supports"):
        np.testing.assert_array_equal(data[name], getattr(packing, name))
        assert data[name].dtype == getattr(packing, name).dtype
    attrs = data["attrs"]
    assert attrs["schema"] == "packbed.packing"
    assert attrs["schema_version"] == 2
    assert attrs["packbed_version"] == __version__
    assert attrs["command"] == "pack --seed 3"
    assert attrs["n_spheres"] == packing.n_spheres == 40
    assert attrs["n_bottom"] + attrs["n_stuck"] + attrs["n_rested"] == 40
    np.testing.assert_array_equal(attrs["seed"], [1, 2, 3])
    assert not any(name.startswith("spec.") for name in attrs)
    assert data["parameters"]["box.ly"] == 0.8
    assert data["parameters"]["stopping.max_spheres"] == 40
    assert data["parameters"]["stopping.max_memory"] is None
    assert data["parameters"]["motion"] == "quasistatic"
    with h5py.File(path) as f:
        assert f["centers"].attrs["units"] == "L"
        params = f["parameters"]
        np.testing.assert_array_equal(params["sizes/radii"][()], [0.1, 0.05])
        assert params["sizes/radii"].attrs["units"] == "L"
        assert params["box/ly"][()] == 0.8
        assert params["adhesion/K"][()] == 0.0  # the constant model: no variant in the path
        assert params["stopping/max_solid_volume"].shape is None  # None: not set
        assert params["stopping/max_solid_volume"].attrs["units"] == "L3"


def test_xdmf_companion_points_at_the_hdf5_datasets(tmp_path, packing):
    path = write_packing(tmp_path / "bed.h5", packing)
    root = ET.parse(tmp_path / "bed.xdmf").getroot()
    grid = root.find("Domain/Grid")
    topology = grid.find("Topology")
    assert topology.get("TopologyType") == "Polyvertex"
    assert topology.get("NumberOfElements") == "40"
    items = grid.findall(".//DataItem")
    assert {item.text.split(":/")[1] for item in items} == {
        "vertex_ids", "centers", "radii", "size_class", "status"}
    assert {a.get("Name") for a in grid.findall("Attribute")} == {"radius", "size_class",
                                                                  "status"}
    with h5py.File(path) as f:
        for item in items:
            file_name, dataset = item.text.split(":/")
            assert file_name == "bed.h5"  # relative: the pair can be moved together
            shape = tuple(int(d) for d in item.get("Dimensions").split())
            assert f[dataset].shape == shape
            assert f[dataset].dtype.itemsize == int(item.get("Precision"))
        np.testing.assert_array_equal(f["vertex_ids"][()], np.arange(40))


def test_existing_files_are_never_overwritten_silently(tmp_path, packing):
    path = tmp_path / "bed.h5"
    write_packing(path, packing, command="first")
    with pytest.raises(OutputExistsError, match=r"bed\.h5 exists"):
        write_packing(path, packing, command="second")
    assert read_packing(path)["attrs"]["command"] == "first"
    (tmp_path / "bed.h5").unlink()
    with pytest.raises(OutputExistsError, match=r"bed\.xdmf exists"):  # the companion counts
        write_packing(path, packing)
    assert not path.exists()
    write_packing(path, packing, command="third", overwrite=True)
    assert read_packing(path)["attrs"]["command"] == "third"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bed.h5", "bed.xdmf"]


def _case(index=0, replicas=3, n=5, particles=None):
    rng = np.random.default_rng(index)
    porosity = rng.random((replicas, n))
    return CaseData(
        index=index, label=f"case {index}",
        parameters=[("adhesion.K", 0.3, "1"), ("sizes.radii", (0.05, 0.005), "L"),
                    ("stopping.max_spheres", None, "1"), ("analysis.kind", "plane", "1")],
        x=np.linspace(0.0, 1.0, n),
        per_packing={"porosity": porosity, "bulk_porosity": porosity.mean(axis=1),
                     "stop_reason": np.array(["bed_full"] * replicas)},
        summaries={"porosity": (porosity.mean(axis=0), porosity.std(axis=0), np.full(n, 3))},
        timing={"build_seconds": rng.random(replicas)},
        attrs={"replicas": replicas},
        particles=particles,
    )


def _write(path, cases, **kwargs):
    return write_results(path, config_text="replicas: 3\n", root_attrs={"base_seed": 7},
                         run_attrs={"n_ranks": 2, "slurm_job_id": None},
                         run_datasets={"rank_busy_seconds": [1.0, 2.0]}, cases=cases,
                         **kwargs)


def test_results_layout_units_and_dimension_scales(tmp_path):
    centers = np.arange(6.0).reshape(2, 3)
    path = _write(tmp_path / "out.h5", [_case(0), _case(1, particles=lambda r: {
        "centers": centers + r, "radii": np.array([0.05, 0.05])})])
    with h5py.File(path) as f:
        assert f.attrs["schema"] == "packbed.sweep"
        assert f.attrs["schema_version"] == 2
        assert f.attrs["base_seed"] == 7
        assert f["config_yaml"].asstr()[()] == "replicas: 3\n"
        assert f["run"].attrs["slurm_job_id"] == ""
        assert f["run/rank_busy_seconds"].attrs["units"] == "s"
        assert f["run/rank_busy_seconds"].attrs["description"] == (
            "time each rank spent computing packings")
        g = f["case_001"]
        assert g["parameters/adhesion/K"][()] == 0.3
        assert g["parameters/sizes/radii"].attrs["units"] == "L"
        assert g["parameters/stopping/max_spheres"].shape is None  # null
        assert g["parameters/analysis/kind"].asstr()[()] == "plane"
        por = g["porosity"]
        assert por.dims[0][0].name == "/case_001/replica"
        assert por.dims[1][0].name == "/case_001/x"
        assert g["porosity_mean"].dims[0][0].name == "/case_001/x"
        assert g["x"].attrs["units"] == "L"
        assert g["porosity_se"].attrs["description"].startswith("standard error")
        np.testing.assert_array_equal(g["particles/r000002/centers"][()], centers + 2)
        assert "particles" not in f["case_000"]
    data = read_results(path)
    assert data["/case_000/stop_reason"].tolist() == ["bed_full"] * 3
    assert data["/case_000@attrs"]["label"] == "case 0"
    run_keys = {k for k in data if RUN_DEPENDENT.search(k)}
    assert run_keys == {"/run@attrs", "/run/rank_busy_seconds", "/case_000/timing@attrs",
                        "/case_000/timing/build_seconds", "/case_001/timing@attrs",
                        "/case_001/timing/build_seconds"}


def test_results_are_written_atomically(tmp_path):
    def failing_cases():
        yield _case(0)
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        _write(tmp_path / "out.h5", failing_cases())
    assert list(tmp_path.iterdir()) == []  # no result, no temporary left behind
    _write(tmp_path / "out.h5", [_case(0)])
    with pytest.raises(OutputExistsError):
        _write(tmp_path / "out.h5", [_case(5)])
    assert "/case_000/porosity" in read_results(tmp_path / "out.h5")
    _write(tmp_path / "out.h5", [_case(5)], overwrite=True)
    assert "/case_005/porosity" in read_results(tmp_path / "out.h5")
    assert [p.name for p in tmp_path.iterdir()] == ["out.h5"]


def test_result_differences_compares_scalars_bit_for_bit(tmp_path):
    """A one-replica case has NaN standard errors: equal files must still compare equal."""
    def case(mean):
        c = _case(0, replicas=1)
        c.summaries["bulk_porosity"] = (np.float64(mean), np.float64(np.nan), np.int64(1))
        return c

    _write(tmp_path / "a.h5", [case(np.nan)])
    _write(tmp_path / "b.h5", [case(np.nan)])
    _write(tmp_path / "c.h5", [case(0.5)])
    assert result_differences(tmp_path / "a.h5", tmp_path / "b.h5") == []
    assert result_differences(tmp_path / "a.h5", tmp_path / "c.h5") == [
        "/case_000/bulk_porosity_mean"]


def test_checkpoint_store_round_trip_is_exact(tmp_path):
    store = CheckpointStore.for_output(tmp_path / "out.h5")
    assert store.directory == tmp_path / "out.h5.partial"
    assert not store.exists()
    store.create({"config_fingerprint": "abc", "sessions": []})
    with pytest.raises(FileExistsError):
        store.create({})
    arrays = {"porosity": np.random.default_rng(0).random(7), "bulk": np.float64(0.1 + 0.2),
              "counts": np.arange(3, dtype=np.int64), "window": np.eye(3)[:, :2]}
    with pytest.raises(RuntimeError, match="before start_log"):
        store.save(0, 0, {}, arrays)
    store.start_log(session=0, rank=1)
    store.save(2, 11, {"rank": 1, "build_seconds": 0.25}, arrays)
    store.save(0, 3, {"rank": 0}, arrays)
    assert store.keys() == [(0, 3), (2, 11)]
    meta, loaded = store.load(2, 11)
    assert meta == {"rank": 1, "build_seconds": 0.25}
    assert loaded.keys() == arrays.keys()
    for name, value in arrays.items():
        assert loaded[name].dtype == np.asarray(value).dtype
        assert loaded[name].shape == np.asarray(value).shape
        assert loaded[name].tobytes() == np.asarray(value).tobytes()
    assert store.load(0, 3, ["counts"])[1].keys() == {"counts"}
    store.save(1, 0, {}, arrays)  # a save after a scan is found without scanning again
    assert CheckpointStore(store.directory).keys() == store.keys() == [(0, 3), (1, 0), (2, 11)]
    manifest = store.read_manifest()
    assert manifest["config_fingerprint"] == "abc"
    assert manifest["schema"] == "packbed.sweep.checkpoint"
    assert not any(p.name.startswith(".") for p in store.directory.iterdir())
    store.remove()
    assert not store.directory.exists()


def test_the_store_has_a_file_per_rank_and_run_not_per_packing(tmp_path):
    for session in range(2):
        for rank in range(3):
            writer = CheckpointStore(tmp_path / "s")
            if session == rank == 0:
                writer.create({"sessions": []})
            writer.start_log(session, rank)
            for replica in range(rank * 100 + session * 50, rank * 100 + session * 50 + 50):
                writer.save(0, replica, {"rank": rank}, {"porosity": np.full(5, replica)})
    store = CheckpointStore(tmp_path / "s")
    assert len(store.keys()) == 300
    assert [p.name for p in store.files()] == [f"s{s:04d}_r{r:06d}.log" for s in range(2)
                                               for r in range(3)]
    assert len(list(store.directory.iterdir())) == 7  # and the manifest
    assert store.load(0, 170)[1]["porosity"].tolist() == [170] * 5


def test_a_record_cut_short_at_any_byte_is_ignored_and_the_rest_kept(tmp_path):
    """A SIGKILL or a node failure while a record is written leaves a torn tail: at every cut
    the earlier records load and the torn one is not read."""
    store = CheckpointStore(tmp_path / "s")
    store.create({"sessions": []})
    store.start_log(0, 0)
    for replica in range(3):
        if replica == 2:
            start = store.files()[0].stat().st_size  # where the last record begins
        store.save(0, replica, {}, {"porosity": np.full(100, float(replica))})
    log = store.files()[0]
    whole = log.read_bytes()
    for cut in [*range(start + 1, start + 80), *range(start + 80, len(whole), 97)]:
        log.write_bytes(whole[:cut])
        reader = CheckpointStore(store.directory)
        assert reader.keys() == [(0, 0), (0, 1)], cut
        torn = f"s0000_r000000.log: incomplete record at byte {start} ignored"
        assert reader.torn_tails() == [torn], cut
        assert reader.load(0, 1)[1]["porosity"][0] == 1.0
    corrupt = bytearray(whole)
    corrupt[-5] ^= 0xFF  # the length is right but the data is not (e.g. zeros after a crash)
    log.write_bytes(bytes(corrupt))
    reader = CheckpointStore(store.directory)
    assert reader.keys() == [(0, 0), (0, 1)]
    torn = f"s0000_r000000.log: record at byte {start} fails its checksum: ignored"
    assert reader.torn_tails() == [torn]
    log.write_bytes(whole)
    assert CheckpointStore(store.directory).keys() == [(0, 0), (0, 1), (0, 2)]


def test_manifest_of_another_tool_is_refused(tmp_path):
    store = CheckpointStore(tmp_path / "s")
    store.directory.mkdir()
    (store.directory / "manifest.json").write_text(json.dumps({"schema": "other"}))
    with pytest.raises(ValueError, match="not a packbed checkpoint store"):
        store.read_manifest()
