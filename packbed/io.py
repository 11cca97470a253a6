"""Files: one packing (HDF5 + XDMF for ParaView), the sweep results file, the checkpoint store.

This is the only module that imports h5py (docs/output-format.md describes every layout). Files
are written to a temporary name in the target directory and renamed into place, so a crash never
leaves a half-written file under the final name, and an existing file is only replaced when the
caller says overwrite.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import socket
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from packbed import __version__
from packbed import params as tree
from packbed.container import BOX_WALLS, RectangularContainer
from packbed.packing import STATUS_NAMES
from packbed.quantities import (
    LENGTH_UNIT,
    SUMMARY_SUFFIXES,
    checkpoint_signature,
    quantity,
    scaled_axis,
)

PACKING_SCHEMA = "packbed.packing"
# 2: the packing's parameters in a parameters/ group, named as in the config (box, not container;
# adhesion.K, sizes.fractions), instead of spec.* root attributes.
PACKING_SCHEMA_VERSION = 2
RESULTS_SCHEMA = "packbed.sweep"
# 2: parameters/box (was parameters/container).
RESULTS_SCHEMA_VERSION = 2
CHECKPOINT_SCHEMA = "packbed.sweep.checkpoint"
CHECKPOINT_SCHEMA_VERSION = 2

# The walls a folded profile's distance is measured from (the box's, along its profile axis).
_FOLDED_WALLS = " or ".join(
    w.description for w in BOX_WALLS if w.axis == RectangularContainer.profile_axis)

# Datasets of a results file that differ between runs of the same config (timings, which rank,
# when): everything else is bit-identical whatever the rank count, order or interruptions.
RUN_DEPENDENT = re.compile(r"^/run($|[/@])|/timing($|[/@])")

_PARTICLE_UNITS = {"centers": LENGTH_UNIT, "radii": LENGTH_UNIT, "size_class": "1",
                   "status": "1", "supports": "1"}
PARTICLE_ARRAYS = tuple(_PARTICLE_UNITS)


class OutputExistsError(FileExistsError):
    """The output file exists and overwriting was not asked for."""


def _fsync_directory(directory: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _commit(tmp: Path, path: Path, overwrite: bool) -> None:
    """Move tmp to path atomically; without overwrite, fail if path exists (no race)."""
    if overwrite:
        os.replace(tmp, path)
    else:
        try:
            os.link(tmp, path)
        except FileExistsError:
            tmp.unlink()
            raise OutputExistsError(f"{path} exists (use overwrite to replace it)") from None
        except OSError:  # a file system without hard links: check, then rename
            if path.exists():
                tmp.unlink()
                raise OutputExistsError(f"{path} exists (use overwrite to replace it)") from None
            os.replace(tmp, path)
        else:
            tmp.unlink()
    _fsync_directory(path.parent)


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


@contextlib.contextmanager
def _atomic_h5(path: Path, overwrite: bool) -> Iterator[h5py.File]:
    """An HDF5 file open for writing under a temporary name, committed to path on success."""
    if path.exists() and not overwrite:
        raise OutputExistsError(f"{path} exists (use overwrite to replace it)")
    tmp = _temporary(path)
    try:
        with h5py.File(tmp, "w-") as f:
            yield f
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        _commit(tmp, path, overwrite)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _write_text_atomic(path: Path, text: str, overwrite: bool) -> None:
    if path.exists() and not overwrite:
        raise OutputExistsError(f"{path} exists (use overwrite to replace it)")
    tmp = _temporary(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        _commit(tmp, path, overwrite)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _attr_value(value: Any) -> Any:
    """A value HDF5 can hold as an attribute (None becomes an empty string: 'not set')."""
    if value is None:
        return ""
    if isinstance(value, (tuple, list)):
        return np.asarray(value)
    return value


def _write_parameters(group: h5py.Group, parameters: Iterable[tuple[str, Any, str]]) -> None:
    """One dataset per (key path, value, unit), at the path with dots as slashes (an empty
    dataset for None: not set), its unit as attribute: the same in both files."""
    for key_path, value, unit in parameters:
        data = h5py.Empty("f8") if value is None else np.asarray(value)
        if isinstance(value, str):
            data = np.asarray(value, dtype=h5py.string_dtype())
        ds = group.create_dataset(key_path.replace(".", "/"), data=data)
        ds.attrs["units"] = unit


# ---------------------------------------------------------------------------------------------
# One packing


def _xdmf(h5_name: str, n: int) -> str:
    """XDMF 2 description of a packing file: the centres as a Polyvertex, per-sphere attributes."""

    def item(dataset: str, dims: str, number: str, precision: int) -> str:
        return (f'<DataItem Dimensions="{dims}" NumberType="{number}" Precision="{precision}" '
                f'Format="HDF">{h5_name}:/{dataset}</DataItem>')

    attributes = [("radius", "radii", "Float", 8), ("size_class", "size_class", "Int", 2),
                  ("status", "status", "Char", 1)]
    attribute_xml = "\n".join(
        f'      <Attribute Name="{name}" AttributeType="Scalar" Center="Node">\n'
        f"        {item(dataset, str(n), number, precision)}\n"
        f"      </Attribute>"
        for name, dataset, number, precision in attributes)
    return f"""<?xml version="1.0" ?>
<!-- packbed packing: open this file in ParaView (Xdmf Reader); spheres are points with a
     radius attribute: use the Point Gaussian representation with Scale Array = radius,
     or the Glyph filter (Sphere, Scale Array radius, Scale Factor 2). -->
<Xdmf Version="2.0">
  <Domain>
    <Grid Name="packing" GridType="Uniform">
      <Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1">
        {item("vertex_ids", str(n), "Int", 4)}
      </Topology>
      <Geometry GeometryType="XYZ">
        {item("centers", f"{n} 3", "Float", 8)}
      </Geometry>
{attribute_xml}
    </Grid>
  </Domain>
</Xdmf>
"""


def write_packing(path, packing, *, command: str | None = None, overwrite: bool = False,
                  attrs: Mapping[str, Any] | None = None, length_unit: str = LENGTH_UNIT) -> Path:
    """Write one packing to path (HDF5) and a ParaView-ready companion path.with_suffix('.xdmf').

    The root holds centers (N, 3) and radii (N,) in deposition order, plus status, supports and
    size_class; the inputs (packing.spec) in parameters/ as the results file stores a case's
    (params.parameters: box/lx, adhesion/K, ...), counts and timing as root attributes. attrs: extra
    root attributes (e.g. the seed). length_unit: the name of L (a sweep config's length_unit),
    which the root attribute and the units of centers and radii carry. Returns the HDF5 path.
    """
    path = Path(path)
    xdmf = path.with_suffix(".xdmf")
    if not overwrite:
        for p in (path, xdmf):
            if p.exists():
                raise OutputExistsError(f"{p} exists (use overwrite to replace it)")
    n = int(packing.n_spheres)
    with _atomic_h5(path, overwrite) as f:
        f.attrs["schema"] = PACKING_SCHEMA
        f.attrs["schema_version"] = PACKING_SCHEMA_VERSION
        f.attrs["packbed_version"] = __version__
        f.attrs["command"] = command or ""
        f.attrs["length_unit"] = LENGTH_UNIT
        f.attrs["n_spheres"] = n
        f.attrs["seconds"] = float(packing.seconds)
        f.attrs["stop_reason"] = str(packing.stop_reason)
        f.attrs["solid_volume"] = float(packing.solid_volume)
        for name, count in packing.status_counts().items():
            f.attrs[f"n_{name}"] = count
        _write_parameters(f.create_group("parameters"), tree.parameters(packing.spec))
        for key, value in (attrs or {}).items():
            f.attrs[key] = _attr_value(value)
        for name, unit in _PARTICLE_UNITS.items():
            ds = f.create_dataset(name, data=np.asarray(getattr(packing, name)))
            ds.attrs["units"] = unit
        f["supports"].attrs["description"] = (
            "up to three contact ids per sphere: " + packing.spec.box.supports_description())
        f["status"].attrs["description"] = "how each sphere came to rest: " + ", ".join(
            f"{code} {name}" for code, name in STATUS_NAMES.items())
        f.create_dataset("vertex_ids", data=np.arange(n, dtype=np.int32))
        f["vertex_ids"].attrs["description"] = "0..N-1: the XDMF Polyvertex connectivity"
        if length_unit != LENGTH_UNIT:
            f.attrs["length_unit"] = length_unit
            _name_length_unit(f, length_unit)
    _write_text_atomic(xdmf, _xdmf(path.name, n), overwrite)
    return path


def read_packing(path) -> dict[str, Any]:
    """The arrays of a packing file (centers, radii, size_class, status, supports), 'attrs', and
    'parameters': {key path: value} (box.lx, adhesion.K, ...; None where not set)."""
    with h5py.File(path, "r") as f:
        out: dict[str, Any] = {name: f[name][()] for name in PARTICLE_ARRAYS}
        out["attrs"] = dict(f.attrs)
        parameters: dict[str, Any] = {}

        def visit(name: str, obj) -> None:
            if isinstance(obj, h5py.Dataset):
                text = h5py.check_string_dtype(obj.dtype) is not None
                value = None if obj.shape is None else (obj.asstr() if text else obj)[()]
                parameters[name.replace("/", ".")] = value

        f["parameters"].visititems(visit)
        out["parameters"] = parameters
    return out


# ---------------------------------------------------------------------------------------------
# The sweep results file


@dataclass
class CaseData:
    """Everything the results file holds for one case, arrays stacked in replica order."""

    index: int
    label: str
    parameters: list[tuple[str, Any, str]]  # (key path, value, unit)
    x: np.ndarray | None  # (n_points,) profile positions along x (a box; None: a tube)
    per_packing: dict[str, np.ndarray]  # name -> (replicas, ...) array
    summaries: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]  # name -> (mean, se, n)
    timing: dict[str, np.ndarray]  # name -> (replicas,) run-dependent figures
    attrs: dict[str, Any] = field(default_factory=dict)
    distance: np.ndarray | None = None  # (m,) distance from the nearer wall, when folded
    z: np.ndarray | None = None  # (n_z,) height-profile positions
    bands: np.ndarray | None = None  # (n_bands + 1,) edges of the height bands
    datasets: dict[str, np.ndarray] = field(default_factory=dict)  # name -> case-wide array
    particles: Callable[[int], Mapping[str, np.ndarray]] | None = None  # replica -> arrays
    replica: np.ndarray | None = None  # replica number of each row (None: 0, 1, ... replicas-1)
    failures: dict[str, np.ndarray] | None = None  # the failed packings (FAILURE_INFO names)
    wall_distance: np.ndarray | None = None  # (m,) a tube's radial positions, in diameters


# Units and descriptions of the datasets of a case's failures group (on_failure: record).
FAILURE_INFO = {
    "replica": ("1", "replica of each failed packing"),
    "seed_entropy": ("1", "SeedSequence entropy [base_seed, case, replica] of each failed packing"),
    "error": ("", "what failed: the engine's message, or the problems check() found"),
    "sphere": ("1", "index of the sphere the engine gave up on (-1: check() refused the bed)"),
    "last_position": (LENGTH_UNIT, "last centre of that sphere (NaN where there is none)"),
    "build_seconds": ("s", "time spent on the packing until it failed"),
    "rank": ("1", "MPI rank that computed the packing"),
    "session": ("1", "which run (0 first, 1 after the first --resume, ...) computed it"),
}


# Units and descriptions of the run group's per-rank datasets (index: MPI rank).
RUN_INFO = {
    "rank_busy_seconds": ("s", "time each rank spent computing packings"),
    "rank_wall_seconds": ("s", "time each rank spent in its task loop"),
    "rank_idle_seconds": ("s", "wall - busy: waiting for tasks or for the others"),
    "rank_packings": ("1", "packings each rank computed"),
}


# Those of them that depend on the run (which rank, which session, how long): failures/timing/.
FAILURE_TIMING = ("build_seconds", "rank", "session")


def _dataset(group: h5py.Group, name: str, data, *, info: str | None = None,
             table: Mapping[str, tuple[str, str]] | None = None) -> h5py.Dataset:
    """A dataset with its units and description: from table[info or name], or by default from
    the registered quantity (packbed.quantities) of that name."""
    data = np.asarray(data)
    if data.dtype.kind in "UO":
        data = data.astype(h5py.string_dtype())
    ds = group.create_dataset(name, data=data)
    if table is None:
        registered = quantity(info or name)
        unit, description = registered.unit, registered.description
    else:
        unit, description = table[info or name]
    ds.attrs["units"] = unit
    if description:
        ds.attrs["description"] = description
    return ds


def _scale(group: h5py.Group, name: str, data, unit: str, description: str,
           scale_name: str) -> h5py.Dataset:
    """A dimension-scale dataset with its units and description."""
    ds = group.create_dataset(name, data=data)
    if unit:
        ds.attrs["units"] = unit
    ds.attrs["description"] = description
    ds.make_scale(scale_name)
    return ds


def _write_case(f: h5py.File, case: CaseData) -> None:
    g = f.create_group(f"case_{case.index:03d}")
    g.attrs["index"] = case.index
    g.attrs["label"] = case.label
    for key, value in case.attrs.items():
        g.attrs[key] = _attr_value(value)
    _write_parameters(g.create_group("parameters"), case.parameters)
    for name, values in case.datasets.items():
        _dataset(g, name, values)
    rows = (np.arange(int(case.attrs["replicas"]), dtype=np.int64) if case.replica is None
            else np.asarray(case.replica, dtype=np.int64))
    replica = g.create_dataset("replica", data=rows)
    replica.attrs["description"] = "replica number of each packing analysed (failed ones left out)"
    replica.make_scale("replica")
    if case.failures is not None:
        failures = g.create_group("failures")
        failures.attrs["description"] = ("packings that failed (on_failure: record): left out of "
                                         "every other dataset of the case")
        timing = failures.create_group("timing")  # run-dependent, as the case's timing/
        for name, values in case.failures.items():
            group = timing if name in FAILURE_TIMING else failures
            _dataset(group, name, values, table=FAILURE_INFO)
    scales = {}
    if case.x is not None:
        scales["x"] = _scale(g, "x", case.x, LENGTH_UNIT, "profile positions", "x")
    if case.wall_distance is not None:
        scales["wall_distance"] = _scale(
            g, "wall_distance", case.wall_distance, "d",
            "distance from the tube wall, in diameters d of the largest size class (the case "
            "attribute diameter, in L)", "distance from the tube wall")
    if case.distance is not None:
        scales["distance"] = _scale(g, "distance", case.distance, LENGTH_UNIT,
                                    f"distance from the nearer wall ({_FOLDED_WALLS})",
                                    "distance from the nearer wall")
    if case.z is not None:
        scales["z"] = _scale(g, "z", case.z, LENGTH_UNIT, "height above the floor", "z")
    if case.bands is not None:
        edges = g.create_dataset("z_band_edges", data=case.bands)
        edges.attrs["units"] = LENGTH_UNIT
        edges.attrs["description"] = "edges of the height bands the window is made of"
        scales["band"] = _scale(g, "z_band", 0.5 * (case.bands[:-1] + case.bands[1:]),
                                LENGTH_UNIT, "height of the middle of each band", "z_band")
    if case.x is not None:  # the box's side walls (a tube's wall is one, with no profile of it)
        names = [wall.name for wall in BOX_WALLS]
        scales["wall"] = _scale(g, "wall", np.array(names, dtype=h5py.string_dtype()), "",
                                "side walls " + ", ".join(w.description for w in BOX_WALLS),
                                "wall")
    # The scale of each profile's last axis (after replica, and class where there is one).
    for name, values in case.per_packing.items():
        ds = _dataset(g, name, values)
        ds.dims[0].attach_scale(replica)
        if scaled_axis(name) is not None:
            ds.dims[ds.ndim - 1].attach_scale(scales[scaled_axis(name)])
    for name, (mean, se, count) in case.summaries.items():
        for suffix, values in zip(SUMMARY_SUFFIXES, (mean, se, count), strict=True):
            ds = _dataset(g, name + suffix, values, info=name)
            ds.attrs["description"] = f"{SUMMARY_SUFFIXES[suffix]} of {name}"
            if suffix == "_n":
                ds.attrs["units"] = "1"
            if scaled_axis(name) is not None:
                ds.dims[ds.ndim - 1].attach_scale(scales[scaled_axis(name)])
    timing = g.create_group("timing")
    for name, values in case.timing.items():
        ds = _dataset(timing, name, values)
        ds.dims[0].attach_scale(replica)
    if case.particles is not None:
        particles = g.create_group("particles")
        for r in rows:
            pg = particles.create_group(f"r{r:06d}")
            for name, values in case.particles(int(r)).items():
                ds = pg.create_dataset(name, data=values)
                ds.attrs["units"] = _PARTICLE_UNITS[name]


def _named_unit(unit: str, length_unit: str) -> str:
    """A unit in L ('L', 'L3', 'L-2') with L called length_unit ('mm', 'mm3', 'mm-2')."""
    rest = unit[len(LENGTH_UNIT):]
    if unit.startswith(LENGTH_UNIT) and (rest == "" or rest.lstrip("-").isdigit()):
        return length_unit + rest
    return unit


def _name_length_unit(f: h5py.File, length_unit: str) -> None:
    """Every units attribute in L of the file given in length_unit instead."""
    def visit(_name: str, obj) -> None:
        unit = obj.attrs.get("units")
        if isinstance(unit, str):
            renamed = _named_unit(unit, length_unit)
            if renamed != unit:
                obj.attrs["units"] = renamed

    f.visititems(visit)


def write_results(path, *, config_text: str, root_attrs: Mapping[str, Any],
                  run_attrs: Mapping[str, Any], run_datasets: Mapping[str, np.ndarray],
                  cases: Iterable[CaseData], overwrite: bool = False,
                  length_unit: str = LENGTH_UNIT) -> Path:
    """Write the sweep results file atomically (see docs/output-format.md for the layout).

    length_unit: the name of the length unit L (the config's length_unit, e.g. mm), which the
    root attribute length_unit and every units attribute in L then carry."""
    path = Path(path)
    with _atomic_h5(path, overwrite) as f:
        f.attrs["schema"] = RESULTS_SCHEMA
        f.attrs["schema_version"] = RESULTS_SCHEMA_VERSION
        f.attrs["packbed_version"] = __version__
        f.attrs["length_unit"] = length_unit
        for key, value in root_attrs.items():
            f.attrs[key] = _attr_value(value)
        f.create_dataset("config_yaml", data=config_text, dtype=h5py.string_dtype())
        run = f.create_group("run")
        run.attrs["hostname"] = socket.gethostname()
        for key, value in run_attrs.items():
            run.attrs[key] = _attr_value(value)
        for name, values in run_datasets.items():
            _dataset(run, name, values, table=RUN_INFO)
        for case in cases:
            _write_case(f, case)
        if length_unit != LENGTH_UNIT:
            _name_length_unit(f, length_unit)
    return path


def _value(ds: h5py.Dataset) -> Any:
    """A dataset's contents: None for an empty one, str (or an object array) for strings."""
    if ds.shape is None:
        return None
    if h5py.check_string_dtype(ds.dtype):
        value = ds.asstr()[()]
        return value if isinstance(value, str) else np.asarray(value, dtype=object)
    return ds[()]


class Results(Mapping):
    """A results (or packing) file open for reading, as a read-only mapping that reads what it
    is asked for: each dataset by its path ('/case_000/porosity_mean') and each group's
    attributes under '<group path>@attrs' ('/@attrs', '/case_000@attrs'), as read_results gives
    them. Iterating lists the names without reading data; `in` reads nothing. Close it (or
    use it in a with block) when done."""

    def __init__(self, path):
        self.path = Path(path)
        self._file = h5py.File(self.path, "r")

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Results:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _node(self, key: str):
        """The h5py object a key names (a group for '...@attrs'), or None."""
        if not isinstance(key, str) or not key.startswith("/"):
            return None
        if key.endswith("@attrs"):
            obj = self._file.get(key[:-len("@attrs")] or "/")
            return obj if isinstance(obj, h5py.Group) else None
        obj = self._file.get(key)
        return obj if isinstance(obj, h5py.Dataset) else None

    def __getitem__(self, key: str) -> Any:
        obj = self._node(key)
        if obj is None:
            raise KeyError(key)
        return dict(obj.attrs) if key.endswith("@attrs") else _value(obj)

    def __contains__(self, key) -> bool:
        return self._node(key) is not None

    def __iter__(self) -> Iterator[str]:
        names = ["/@attrs"]

        def visit(name: str, obj) -> None:
            names.append("/" + name + ("" if isinstance(obj, h5py.Dataset) else "@attrs"))

        self._file.visititems(visit)
        return iter(names)

    def __len__(self) -> int:
        return sum(1 for _ in self)


def open_results(path) -> Results:
    """A results or packing file open for lazy reading (see Results)."""
    return Results(path)


def read_results(path) -> dict[str, Any]:
    """Every dataset of a results file by its path ('/case_000/porosity', ...), and every
    group's attributes under '<group path>@attrs'; strings come back as str. Reads the whole
    file, particles included: open_results reads only what is asked for."""
    with open_results(path) as results:
        return dict(results.items())


def result_differences(a, b) -> list[str]:
    """Names of the datasets and attribute sets in which two results files differ, leaving out
    the run-dependent ones (RUN_DEPENDENT): empty for two runs of one config."""
    da, db = read_results(a), read_results(b)
    differ = sorted(set(da) ^ set(db))
    for key in sorted(set(da) & set(db)):
        if RUN_DEPENDENT.search(key):
            continue
        va, vb = da[key], db[key]
        if isinstance(va, np.generic):  # a scalar dataset: compare bits (NaN equals NaN)
            va, vb = np.asarray(va), np.asarray(vb)
        if key.endswith("@attrs"):
            same = va.keys() == vb.keys() and all(
                np.array_equal(va[k], vb[k]) for k in va)
        elif isinstance(va, np.ndarray) and va.dtype != object:
            same = va.dtype == vb.dtype and va.shape == vb.shape and va.tobytes() == vb.tobytes()
        elif isinstance(va, np.ndarray):
            same = va.tolist() == vb.tolist()
        else:
            same = va == vb
        if not same:
            differ.append(key)
    return differ


# ---------------------------------------------------------------------------------------------
# The checkpoint store: append-only logs, one per rank and run, in OUT.h5.partial/


_LOG = re.compile(r"^s(\d{4})_r(\d{6})\.log$")
_MAGIC = b"PBCK"
# A record: magic, case, replica, payload length, CRC-32 of the case, replica and payload; then
# the payload: the length of a JSON index (uint32), the index {"meta": ..., "arrays": [[name,
# dtype, shape], ...]}, and the arrays' bytes in that order (C order). Not .npz: decoding a zip
# archive took 10 ms per packing, 1,000 s of rank 0's final assembly for 100,000 packings.
_HEADER = struct.Struct("<4sIIQI")
_INDEX_LENGTH = struct.Struct("<I")


def _encode(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> bytes:
    """The payload of one record (see _HEADER)."""
    values = {name: np.asarray(value) for name, value in arrays.items()}  # tobytes: C order
    for name, value in values.items():
        if value.dtype.hasobject:
            raise ValueError(f"checkpoint array {name!r} has dtype object")
    index = json.dumps({"meta": dict(meta),
                        "arrays": [[name, value.dtype.str, list(value.shape)]
                                   for name, value in values.items()]}).encode()
    return b"".join([_INDEX_LENGTH.pack(len(index)), index,
                     *(value.tobytes() for value in values.values())])


def _decode(payload: bytearray, names: Iterable[str] | None
            ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(meta, arrays) from a payload; the arrays are views of it (names: only these, all of
    which it must hold, unless it holds no arrays at all: a failed packing's record)."""
    (length,) = _INDEX_LENGTH.unpack_from(payload)
    index = json.loads(payload[_INDEX_LENGTH.size:_INDEX_LENGTH.size + length])
    wanted = None if names is None else set(names)
    offset = _INDEX_LENGTH.size + length
    arrays = {}
    for name, dtype, shape in index["arrays"]:
        dtype = np.dtype(dtype)
        count = math.prod(shape)
        if wanted is None or name in wanted:
            # One object a view (frombuffer then reshape made two): rank 0 keeps 100,000s.
            arrays[name] = np.ndarray(tuple(shape), dtype, buffer=payload, offset=offset)
        offset += count * dtype.itemsize
    if wanted is not None and index["arrays"] and wanted - arrays.keys():
        raise KeyError(f"not in the checkpoint: {sorted(wanted - arrays.keys())}")
    return index["meta"], arrays


@dataclass(frozen=True)
class _Record:
    path: Path
    offset: int  # of the payload
    length: int
    crc: int


class CheckpointStore:
    """Finished packings of a sweep, saved at once so that a killed run loses nothing finished.

    Each rank appends its packings to its own log for the run, sNNNN_rNNNNNN.log (session,
    rank), one length-prefixed, checksummed record per packing, flushed and fsync'ed before the
    next packing starts: the number of files grows with ranks and resumed runs, not with
    packings (parallel file systems handle 100,000 small files in a directory badly). Only the
    record being written when a process dies can be incomplete, and it is the last of its log:
    the scan ignores a tail that is short or fails its checksum (that packing is computed
    again), and every load checks the checksum, so nothing half-written is ever read. A new run
    writes new logs, never after a torn tail. The directory must be on a file system every rank
    sees; manifest.json identifies the sweep the records belong to.
    """

    MANIFEST = "manifest.json"

    def __init__(self, directory):
        self.directory = Path(directory)
        self._log: Path | None = None
        self._records: dict[tuple[int, int], _Record] | None = None
        self._torn: list[str] = []

    @staticmethod
    def for_output(output) -> CheckpointStore:
        """The store beside an output file: OUT.h5 -> OUT.h5.partial/."""
        output = Path(output)
        return CheckpointStore(output.with_name(output.name + ".partial"))

    def exists(self) -> bool:
        return (self.directory / self.MANIFEST).is_file()

    def create(self, manifest: Mapping[str, Any]) -> None:
        """Make the directory (which must not hold a store yet) and write its manifest, with
        the quantities its records hold (packbed.quantities.checkpoint_signature)."""
        self.directory.mkdir(parents=False, exist_ok=True)
        if self.exists():
            raise FileExistsError(f"{self.directory} already holds a checkpoint store")
        self.write_manifest({**manifest, "quantities": checkpoint_signature()})

    def read_manifest(self) -> dict[str, Any]:
        with open(self.directory / self.MANIFEST, encoding="utf-8") as fh:
            manifest = json.load(fh)
        if manifest.get("schema") != CHECKPOINT_SCHEMA:
            raise ValueError(f"{self.directory}: not a packbed checkpoint store")
        return manifest

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        data = {"schema": CHECKPOINT_SCHEMA, "schema_version": CHECKPOINT_SCHEMA_VERSION,
                **manifest}
        _write_text_atomic(self.directory / self.MANIFEST, json.dumps(data, indent=1) + "\n",
                           overwrite=True)

    def start_log(self, session: int, rank: int) -> None:
        """Append this process's saves to the log of (session, rank), created on first save."""
        self._log = self.directory / f"s{session:04d}_r{rank:06d}.log"

    def save(self, case: int, replica: int, meta: Mapping[str, Any],
             arrays: Mapping[str, np.ndarray]) -> None:
        """Append one finished packing (JSON-able meta, named arrays) to this process's log and
        fsync it: on return it survives a crash of the process or the node."""
        if self._log is None:
            raise RuntimeError("CheckpointStore.save before start_log")
        payload = _encode(meta, arrays)
        crc = _checksum(case, replica, payload)
        created = not self._log.exists()
        with open(self._log, "ab") as fh:
            offset = fh.seek(0, os.SEEK_END) + _HEADER.size
            fh.write(_HEADER.pack(_MAGIC, case, replica, len(payload), crc) + payload)
            fh.flush()
            os.fsync(fh.fileno())
        if created:
            _fsync_directory(self.directory)
        if self._records is not None:
            self._records.setdefault((case, replica), _Record(self._log, offset, len(payload),
                                                              crc))

    def _scan(self, fresh: bool = False) -> dict[tuple[int, int], _Record]:
        """Every complete record of every log, by (case, replica); the first copy wins. The
        index is kept for load(); fresh: read the logs again (other processes append)."""
        if self._records is not None and not fresh:
            return self._records
        records: dict[tuple[int, int], _Record] = {}
        torn = []
        for path in sorted(p for p in self.directory.iterdir() if _LOG.match(p.name)):
            found, problem = self._scan_log(path)
            for key, record in found:
                records.setdefault(key, record)
            if problem is not None:
                torn.append(f"{path.name}: {problem}")
        self._records, self._torn = records, torn
        return records

    @staticmethod
    def _scan_log(path: Path) -> tuple[list, str | None]:
        """The records of one log and what is wrong with its tail (None when nothing)."""
        found: list[tuple[tuple[int, int], _Record]] = []
        size = path.stat().st_size
        with open(path, "rb") as fh:
            offset = 0
            while offset < size:
                header = fh.read(_HEADER.size)
                if len(header) < _HEADER.size:
                    return found, f"incomplete record at byte {offset} ignored"
                magic, case, replica, length, crc = _HEADER.unpack(header)
                start = offset + _HEADER.size
                if magic != _MAGIC or start + length > size:
                    return found, f"incomplete record at byte {offset} ignored"
                record = _Record(path, start, length, crc)
                if start + length == size and not _intact(fh, record, case, replica):
                    return found, f"record at byte {offset} fails its checksum: ignored"
                found.append(((case, replica), record))
                offset = start + length
                fh.seek(offset)
        return found, None

    def keys(self) -> list[tuple[int, int]]:
        """(case, replica) of every stored packing, sorted (as on disk now)."""
        return sorted(self._scan(fresh=True))

    def torn_tails(self) -> list[str]:
        """What the scan ignored, one line per log ('s0000_r000003.log: incomplete ...')."""
        self._scan(fresh=True)
        return list(self._torn)

    def load(self, case: int, replica: int, names: Iterable[str] | None = None
             ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays) of one stored packing; names: only these arrays (default all)."""
        records = self._scan()
        record = records.get((case, replica)) or self._scan(fresh=True)[case, replica]
        payload = bytearray(record.length)
        with open(record.path, "rb") as fh:
            fh.seek(record.offset)
            fh.readinto(payload)
        if _checksum(case, replica, payload) != record.crc:
            raise ValueError(f"{record.path}: the record of case {case} replica {replica} "
                             "fails its checksum")
        return _decode(payload, names)

    def files(self) -> list[Path]:
        """The logs, sorted (for counting: they grow with ranks and runs, not packings)."""
        return sorted(p for p in self.directory.iterdir() if _LOG.match(p.name))

    def remove(self) -> None:
        shutil.rmtree(self.directory)


def _checksum(case: int, replica: int, payload: bytes) -> int:
    """CRC-32 of a record's key and payload."""
    return zlib.crc32(payload, zlib.crc32(struct.pack("<II", case, replica)))


def _intact(fh, record: _Record, case: int, replica: int) -> bool:
    """Whether a record's payload, read from the open log fh, matches its checksum."""
    fh.seek(record.offset)
    return _checksum(case, replica, fh.read(record.length)) == record.crc
