"""Files: one packing (HDF5 + XDMF for ParaView), the sweep results file, the checkpoint store.

This is the only module that imports h5py (docs/output-format.md describes every layout). Files
are written to a temporary name in the target directory and renamed into place, so a crash never
leaves a half-written file under the final name, and an existing file is only replaced when the
caller says overwrite.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import socket
import zipfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from packbed import __version__
from packbed.profiles import SIDE_WALLS

PACKING_SCHEMA = "packbed.packing"
PACKING_SCHEMA_VERSION = 1
RESULTS_SCHEMA = "packbed.sweep"
RESULTS_SCHEMA_VERSION = 1
CHECKPOINT_SCHEMA = "packbed.sweep.checkpoint"
CHECKPOINT_SCHEMA_VERSION = 1

# Length unit of packbed geometry: the container's unit (the paper's container size, L = 1).
LENGTH_UNIT = "L"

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


def _flatten(obj: Any, prefix: str) -> dict[str, Any]:
    """Dotted names and leaf values of a (nested) dataclass, with each block's type name."""
    out = {f"{prefix}type": type(obj).__name__}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value):
            out.update(_flatten(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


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
                  attrs: Mapping[str, Any] | None = None) -> Path:
    """Write one packing to path (HDF5) and a ParaView-ready companion path.with_suffix('.xdmf').

    The root holds centers (N, 3) and radii (N,) in deposition order, plus status, supports and
    size_class; the inputs (packing.spec), counts and timing are root attributes. attrs: extra
    root attributes (e.g. the seed). Returns the HDF5 path.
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
        for key, value in _flatten(packing.spec, "spec.").items():
            f.attrs[key] = _attr_value(value)
        for key, value in (attrs or {}).items():
            f.attrs[key] = _attr_value(value)
        for name, unit in _PARTICLE_UNITS.items():
            ds = f.create_dataset(name, data=np.asarray(getattr(packing, name)))
            ds.attrs["units"] = unit
        f["supports"].attrs["description"] = (
            "up to three contact ids per sphere: sphere indices, walls -2 x=0, -3 x=lx, "
            "-4 y=0, -5 y=ly, -1 unused")
        f["status"].attrs["description"] = "0 on the bottom, 1 stuck (adhesion), 2 rested"
        f.create_dataset("vertex_ids", data=np.arange(n, dtype=np.int32))
        f["vertex_ids"].attrs["description"] = "0..N-1: the XDMF Polyvertex connectivity"
    _write_text_atomic(xdmf, _xdmf(path.name, n), overwrite)
    return path


def read_packing(path) -> dict[str, Any]:
    """The arrays of a packing file (centers, radii, size_class, status, supports) and 'attrs'."""
    with h5py.File(path, "r") as f:
        out: dict[str, Any] = {name: f[name][()] for name in PARTICLE_ARRAYS}
        out["attrs"] = dict(f.attrs)
    return out


# ---------------------------------------------------------------------------------------------
# The sweep results file


@dataclass
class CaseData:
    """Everything the results file holds for one case, arrays stacked in replica order."""

    index: int
    label: str
    parameters: list[tuple[str, Any, str]]  # (key path, value, unit)
    x: np.ndarray  # (n_points,) profile positions
    per_packing: dict[str, np.ndarray]  # name -> (replicas, ...) array
    summaries: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]  # name -> (mean, se, n)
    timing: dict[str, np.ndarray]  # name -> (replicas,) run-dependent figures
    attrs: dict[str, Any] = field(default_factory=dict)
    distance: np.ndarray | None = None  # (m,) distance from the nearer wall, when folded
    z: np.ndarray | None = None  # (n_z,) height-profile positions
    bands: np.ndarray | None = None  # (n_bands + 1,) edges of the height bands
    datasets: dict[str, np.ndarray] = field(default_factory=dict)  # name -> case-wide array
    particles: Callable[[int], Mapping[str, np.ndarray]] | None = None  # replica -> arrays


# Units and descriptions of the per-packing datasets the sweep writes.
DATASET_INFO = {
    "porosity": ("1", "porosity profile along x of each packing (replica, x)"),
    "porosity_folded": ("1", "profile averaged over the walls x=0 and x=lx (replica, distance)"),
    "porosity_z": ("1", "porosity profile along z over the window's x-y rectangle (replica, z)"),
    "mean_coordination": ("1", "mean contacts per sphere (spheres, walls, floor) in the window"),
    "wall_contact_density": (f"{LENGTH_UNIT}-2",
                             "spheres touching each side wall per area of its window face"),
    "stuck_fraction": ("1", "fraction of the spheres stuck by adhesion"),
    "rested_fraction": ("1", "fraction of the spheres at rest on three supports"),
    "bulk_porosity": ("1", "porosity of the window's core (3 diameters clear of side walls)"),
    "bulk_porosity_bands": ("1", "porosity of the core in each height band (replica, band)"),
    "porosity_drift": ("1", "change of core porosity across the window (slope x height)"),
    "solid_fraction_z_by_class": ("1", "solid fraction of each class along z (replica, class, z)"),
    "class_fraction": ("1", "volume fraction of each size class in the window core's solid"),
    "composition_drift": ("1", "change of each class fraction across the window (slope x height)"),
    "bed_top": (LENGTH_UNIT, "height of the highest sphere top max(z + r)"),
    "adhesion_radii": (LENGTH_UNIT, "radii at which the hamaker adhesion is evaluated"),
    "adhesion_force_ratio": ("1", "F/(m g) of a sphere (row radius) on a support (column)"),
    "adhesion_K": ("1", "K = min(1, F/(m g)) of a sphere (row radius) on a support (column)"),
    "adhesion_wall_force_ratio": ("1", "F/(m g) of a sphere on a wall (0 without wall adhesion)"),
    "adhesion_K_wall": ("1", "K_wall = min(1, F/(m g)) of a sphere on a wall"),
    "window": (LENGTH_UNIT, "measuring window [[x0, x1], [y0, y1], [z0, z1]], the case's own"),
    "seed_entropy": ("1", "SeedSequence entropy [base_seed, case, replica] of each packing"),
    "n_spheres": ("1", "spheres in the packing"),
    "n_by_class": ("1", "spheres per size class (replica, class)"),
    "n_bottom": ("1", "spheres resting on the bottom"),
    "n_stuck": ("1", "spheres stuck by adhesion"),
    "n_rested": ("1", "spheres at rest on three supports"),
    "solid_volume": (f"{LENGTH_UNIT}3", "solid volume of the packing"),
    "stop_reason": ("", "why filling stopped"),
    "build_seconds": ("s", "engine time of the packing"),
    "analysis_seconds": ("s", "time of check() and of the analysis of the packing"),
    "rank": ("1", "MPI rank that computed the packing"),
    "session": ("1", "which run (0 first, 1 after the first --resume, ...) computed it"),
}


def _dataset(group: h5py.Group, name: str, data, *, info: str | None = None) -> h5py.Dataset:
    """A dataset with its units and description (from DATASET_INFO[info or name])."""
    data = np.asarray(data)
    if data.dtype.kind == "U":
        data = data.astype(h5py.string_dtype())
    ds = group.create_dataset(name, data=data)
    unit, description = DATASET_INFO.get(info or name, ("1", ""))
    ds.attrs["units"] = unit
    if description:
        ds.attrs["description"] = description
    return ds


_SUMMARY_INFO = {"_mean": "mean over the packings", "_se": "standard error of the mean (ddof=1)",
                 "_n": "number of packings with a finite value"}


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
    params = g.create_group("parameters")
    for key_path, value, unit in case.parameters:
        data = h5py.Empty("f8") if value is None else np.asarray(value)
        if isinstance(value, str):
            data = np.asarray(value, dtype=h5py.string_dtype())
        ds = params.create_dataset(key_path.replace(".", "/"), data=data)
        ds.attrs["units"] = unit
    for name, values in case.datasets.items():
        _dataset(g, name, values)
    n_rep = int(case.attrs["replicas"])
    replica = g.create_dataset("replica", data=np.arange(n_rep, dtype=np.int64))
    replica.make_scale("replica")
    scales = {"x": _scale(g, "x", case.x, LENGTH_UNIT, "profile positions", "x")}
    if case.distance is not None:
        scales["distance"] = _scale(g, "distance", case.distance, LENGTH_UNIT,
                                    "distance from the nearer wall (x=0 or x=lx)",
                                    "distance from the nearer wall")
    if case.z is not None:
        scales["z"] = _scale(g, "z", case.z, LENGTH_UNIT, "height above the floor", "z")
    if case.bands is not None:
        edges = g.create_dataset("z_band_edges", data=case.bands)
        edges.attrs["units"] = LENGTH_UNIT
        edges.attrs["description"] = "edges of the height bands the window is made of"
        scales["band"] = _scale(g, "z_band", 0.5 * (case.bands[:-1] + case.bands[1:]),
                                LENGTH_UNIT, "height of the middle of each band", "z_band")
    scales["wall"] = _scale(g, "wall", np.array(SIDE_WALLS, dtype=h5py.string_dtype()), "",
                            "side walls x = 0, x = lx, y = 0, y = ly", "wall")
    # The scale of each profile's last axis (after replica, and class where there is one).
    axis_of = {"porosity": "x", "porosity_folded": "distance", "porosity_z": "z",
               "wall_contact_density": "wall", "bulk_porosity_bands": "band",
               "solid_fraction_z_by_class": "z"}
    for name, values in case.per_packing.items():
        ds = _dataset(g, name, values)
        ds.dims[0].attach_scale(replica)
        if name in axis_of:
            ds.dims[ds.ndim - 1].attach_scale(scales[axis_of[name]])
    for name, (mean, se, count) in case.summaries.items():
        for suffix, values in (("_mean", mean), ("_se", se), ("_n", count)):
            ds = _dataset(g, name + suffix, values, info=name)
            ds.attrs["description"] = f"{_SUMMARY_INFO[suffix]} of {name}"
            if suffix == "_n":
                ds.attrs["units"] = "1"
            if name in axis_of:
                ds.dims[ds.ndim - 1].attach_scale(scales[axis_of[name]])
    timing = g.create_group("timing")
    for name, values in case.timing.items():
        ds = _dataset(timing, name, values)
        ds.dims[0].attach_scale(replica)
    if case.particles is not None:
        particles = g.create_group("particles")
        for r in range(n_rep):
            pg = particles.create_group(f"r{r:06d}")
            for name, values in case.particles(r).items():
                ds = pg.create_dataset(name, data=values)
                ds.attrs["units"] = _PARTICLE_UNITS[name]


def write_results(path, *, config_text: str, root_attrs: Mapping[str, Any],
                  run_attrs: Mapping[str, Any], run_datasets: Mapping[str, np.ndarray],
                  cases: Iterable[CaseData], overwrite: bool = False) -> Path:
    """Write the sweep results file atomically (see docs/output-format.md for the layout)."""
    path = Path(path)
    with _atomic_h5(path, overwrite) as f:
        f.attrs["schema"] = RESULTS_SCHEMA
        f.attrs["schema_version"] = RESULTS_SCHEMA_VERSION
        f.attrs["packbed_version"] = __version__
        f.attrs["length_unit"] = LENGTH_UNIT
        for key, value in root_attrs.items():
            f.attrs[key] = _attr_value(value)
        f.create_dataset("config_yaml", data=config_text, dtype=h5py.string_dtype())
        run = f.create_group("run")
        run.attrs["hostname"] = socket.gethostname()
        for key, value in run_attrs.items():
            run.attrs[key] = _attr_value(value)
        for name, values in run_datasets.items():
            run.create_dataset(name, data=np.asarray(values))
        for case in cases:
            _write_case(f, case)
    return path


def read_results(path) -> dict[str, Any]:
    """Every dataset of a results file by its path ('/case_000/porosity', ...), and every
    group's attributes under '<group path>@attrs'; strings come back as str."""
    out: dict[str, Any] = {}

    def visit(name: str, obj) -> None:
        key = "/" + name
        if isinstance(obj, h5py.Dataset):
            if obj.shape is None:
                out[key] = None
            elif h5py.check_string_dtype(obj.dtype):
                value = obj.asstr()[()]
                out[key] = value if isinstance(value, str) else np.asarray(value, dtype=object)
            else:
                out[key] = obj[()]
        else:
            out[key + "@attrs"] = dict(obj.attrs)

    with h5py.File(path, "r") as f:
        out["/@attrs"] = dict(f.attrs)
        f.visititems(visit)
    return out


def result_differences(a, b) -> list[str]:
    """Names of the datasets and attribute sets in which two results files differ, leaving out
    the run-dependent ones (RUN_DEPENDENT): empty for two runs of one config."""
    da, db = read_results(a), read_results(b)
    differ = sorted(set(da) ^ set(db))
    for key in sorted(set(da) & set(db)):
        if RUN_DEPENDENT.search(key):
            continue
        va, vb = da[key], db[key]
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
# The checkpoint store: one .npz per finished packing in OUT.h5.partial/


_ENTRY = re.compile(r"^c(\d{5})_r(\d{6})\.npz$")


class CheckpointStore:
    """Finished packings of a sweep, one file each, so that a killed run loses nothing.

    Each entry is written to a temporary name, flushed to disk and renamed, so an entry either
    exists whole or not at all; any rank may write entries (the directory must then be on a file
    system all ranks see). manifest.json identifies the sweep the entries belong to.
    """

    MANIFEST = "manifest.json"

    def __init__(self, directory):
        self.directory = Path(directory)

    @staticmethod
    def for_output(output) -> CheckpointStore:
        """The store beside an output file: OUT.h5 -> OUT.h5.partial/."""
        output = Path(output)
        return CheckpointStore(output.with_name(output.name + ".partial"))

    def exists(self) -> bool:
        return (self.directory / self.MANIFEST).is_file()

    def create(self, manifest: Mapping[str, Any]) -> None:
        """Make the directory (which must not hold a store yet) and write its manifest."""
        self.directory.mkdir(parents=False, exist_ok=True)
        if self.exists():
            raise FileExistsError(f"{self.directory} already holds a checkpoint store")
        self.write_manifest(manifest)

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

    def _entry(self, case: int, replica: int) -> Path:
        return self.directory / f"c{case:05d}_r{replica:06d}.npz"

    def save(self, case: int, replica: int, meta: Mapping[str, Any],
             arrays: Mapping[str, np.ndarray]) -> None:
        """Store one finished packing: JSON-able meta and named arrays, durably and atomically."""
        path = self._entry(case, replica)
        tmp = _temporary(path)
        try:
            with open(tmp, "wb") as fh:
                np.savez(fh, __meta__=np.asarray(json.dumps(dict(meta))), **arrays)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()

    def keys(self) -> list[tuple[int, int]]:
        """(case, replica) of every stored packing, sorted."""
        found = []
        for p in self.directory.iterdir():
            m = _ENTRY.match(p.name)
            if m:
                found.append((int(m.group(1)), int(m.group(2))))
        return sorted(found)

    def load(self, case: int, replica: int, names: Iterable[str] | None = None
             ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays) of one entry; names: only these arrays (default all)."""
        with open(self._entry(case, replica), "rb") as fh, np.load(fh, allow_pickle=False) as z:
            meta = json.loads(str(z["__meta__"]))
            wanted = [n for n in z.files if n != "__meta__"] if names is None else list(names)
            return meta, {n: z[n] for n in wanted}

    def discard_unreadable(self) -> list[tuple[int, int]]:
        """Rename entries that cannot be read (e.g. cut short by a node failure) to *.bad, so
        they are computed again; return their keys."""
        bad = []
        for key in self.keys():
            try:
                self.load(*key)
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
                path = self._entry(*key)
                os.replace(path, path.with_name(path.name + ".bad"))
                bad.append(key)
        return bad

    def remove(self) -> None:
        shutil.rmtree(self.directory)
