"""Exact porosity profiles, bulk porosity and structure figures of a packed bed.

Every core function takes plain arrays: ``centers`` (N, 3), ``radii`` (N,) and the box dims
``box = (lx, ly, height)`` of the container [0, lx] x [0, ly] x [0, height]. Profiles are exact
(closed-form areas and volumes, see ``packbed.kernels.sections``); formulas and defaults are
described in docs/profiles.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from packbed.container import BOX_WALLS, Container
from packbed.kernels import contacts as _contacts
from packbed.kernels import sections as _sections
from packbed.packing import STATUS_NAMES, Box

AXES = ("x", "y", "z")
KINDS = ("plane", "slab")
SIDE_WALLS = tuple(wall.name for wall in BOX_WALLS)
WALLS = (*SIDE_WALLS, "floor")

# Default window and bulk margins, in largest sphere diameters.
DEFAULT_MARGIN_DIAMETERS = 3.0
# Default contact tolerance, as a fraction of the largest sphere diameter.
DEFAULT_CONTACT_TOL = 1e-9
# Upper bound on grid cells per sphere of a class in the contact search.
_CELLS_PER_SPHERE = 4.0


def _axis_index(axis: str) -> int:
    if axis not in AXES:
        raise ValueError(f"axis {axis!r} not in options: {', '.join(AXES)}")
    return AXES.index(axis)


def _box(box) -> np.ndarray:
    """(lx, ly, height) from a packbed.packing.Box or any three lengths."""
    if hasattr(box, "as_array"):
        box = box.as_array()
    dims = np.asarray(box, dtype=np.float64)
    if dims.shape != (3,) or not np.all(np.isfinite(dims)) or np.any(dims <= 0.0):
        raise ValueError(f"box must be three positive lengths (lx, ly, height), got {box!r}")
    return dims


def _container(box) -> Container:
    """The container of ``box``: a Container as given, else the Box of three lengths."""
    return box if isinstance(box, Container) else Box(*(float(v) for v in _box(box)))


def _spheres(centers, radii) -> tuple[np.ndarray, np.ndarray]:
    c = np.ascontiguousarray(centers, dtype=np.float64)
    r = np.ascontiguousarray(radii, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"centers must have shape (N, 3), got {c.shape}")
    if r.shape != (c.shape[0],):
        raise ValueError(f"radii must have shape ({c.shape[0]},), got {r.shape}")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r)) and np.all(r > 0.0)):
        raise ValueError("centers must be finite and radii finite and positive")
    return c, r


def packing_arrays(packing) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """(centers, radii, box) of an engine ``Packing`` (attributes centers, radii, spec.box)."""
    b = packing.spec.box
    return packing.centers, packing.radii, (float(b.lx), float(b.ly), float(b.height))


@dataclass(frozen=True)
class Window:
    """Axis-aligned measuring region of the box; a bound left as None is the box's own wall.

    A profile along one axis uses the window's ranges of the two other axes (along x: the y and
    z ranges); bulk porosity and wall-contact densities use all of it.
    """

    y0: float | None = None
    y1: float | None = None
    z0: float | None = None
    z1: float | None = None
    x0: float | None = None
    x1: float | None = None

    def bounds(self, box) -> np.ndarray:
        """Resolved bounds [[x0, x1], [y0, y1], [z0, z1]], checked to lie in the box."""
        dims = _box(box)
        given = ((self.x0, self.x1), (self.y0, self.y1), (self.z0, self.z1))
        out = np.empty((3, 2))
        for k, (lo, hi) in enumerate(given):
            lo = 0.0 if lo is None else float(lo)
            hi = dims[k] if hi is None else float(hi)
            if not (0.0 <= lo < hi <= dims[k]):
                raise ValueError(
                    f"window {AXES[k]} range [{lo}, {hi}] must satisfy 0 <= lo < hi <= {dims[k]}"
                )
            out[k] = lo, hi
        return out

    def transverse(self, axis: str, box) -> tuple[float, float, float, float]:
        """(u0, u1, v0, v1): the window's ranges of the two axes other than ``axis``, in order."""
        k = _axis_index(axis)
        b = self.bounds(box)
        (u0, u1), (v0, v1) = (b[j] for j in range(3) if j != k)
        return float(u0), float(u1), float(v0), float(v1)


def bed_top(centers, radii) -> float:
    """Height of the highest sphere top, max(z + r): the rough top surface of the bed."""
    c, r = _spheres(centers, radii)
    if r.size == 0:
        raise ValueError("an empty bed has no top")
    return float(np.max(c[:, 2] + r))


def default_window(centers, radii, box, *, n_diameters: float = DEFAULT_MARGIN_DIAMETERS) -> Window:
    """n largest diameters clear of the side walls, the floor and the bed top.

    A profile along x then sees the x walls only: near the y walls the bed is looser, and a
    plane x = const spanning them would level off above the bulk porosity. Raises ValueError when
    the box or the bed is too small to leave anything inside the margins.
    """
    dims = _box(box)
    c, r = _spheres(centers, radii)
    if r.size == 0:
        raise ValueError("an empty bed has no default window")
    margin = n_diameters * 2.0 * float(r.max())
    ranges = [(margin, dims[0] - margin), (margin, dims[1] - margin),
              (margin, bed_top(c, r) - margin)]
    for axis, (lo, hi) in zip(AXES, ranges, strict=True):
        if not hi > lo:
            raise ValueError(
                f"bed too small for a window {n_diameters} largest diameters ({margin}) from "
                f"its walls, floor and top: {axis} range [{lo}, {hi}]; give a window explicitly"
            )
    (x0, x1), (y0, y1), (z0, z1) = ranges
    return Window(y0=y0, y1=y1, z0=z0, z1=z1, x0=x0, x1=x1)


@dataclass(frozen=True)
class _Sorted:
    """Spheres permuted to (profile axis, transverse u, transverse v), grouped and sorted."""

    a: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    group_start: np.ndarray
    group_rmax: np.ndarray


def _radius_classes(radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Class of each sphere (0 = largest) and largest radius per class; in a class r > rmax/2."""
    if radii.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    distinct = np.unique(radii)[::-1]
    tops = [distinct[0]]
    for value in distinct[1:]:
        if value <= 0.5 * tops[-1]:
            tops.append(value)
    tops = np.asarray(tops)
    # class k holds radii in (tops[k+1], tops[k]]
    cls = np.searchsorted(-tops, -radii, side="right") - 1
    return cls.astype(np.int64), tops


def axis_order(centers, axis: str) -> np.ndarray:
    """The spheres in ascending order of their coordinate along axis (ties in index order): what
    a profile along that axis sorts by, to pass as its ``order`` when several profiles along
    one axis are taken of one bed (or, through subset_order, of parts of it)."""
    return np.argsort(np.asarray(centers)[:, _axis_index(axis)], kind="stable")


def subset_order(order: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The order of the spheres selected by mask (indices into the selection) from the order of
    all of them: axis_order(centers[mask], axis) = subset_order(axis_order(centers, axis), mask)."""
    rank = np.cumsum(mask) - 1
    return rank[order[mask[order]]]


def _sorted_along(centers: np.ndarray, radii: np.ndarray, axis: str, order=None) -> _Sorted:
    k = _axis_index(axis)
    cls, tops = _radius_classes(radii)
    a = centers[:, k]
    if order is None:
        order = np.lexsort((a, cls))
    elif tops.size > 1:
        # a stable sort by class of the order along a: the order lexsort((a, cls)) gives
        order = order[np.argsort(cls[order], kind="stable")]
    others = [j for j in range(3) if j != k]
    start = np.zeros(tops.size + 1, dtype=np.int64)
    np.cumsum(np.bincount(cls, minlength=tops.size), out=start[1:])
    return _Sorted(
        a=np.ascontiguousarray(a[order]),
        u=np.ascontiguousarray(centers[order, others[0]]),
        v=np.ascontiguousarray(centers[order, others[1]]),
        r=np.ascontiguousarray(radii[order]),
        group_start=start,
        group_rmax=tops,
    )


def _positions(positions, length: float) -> np.ndarray:
    p = np.ascontiguousarray(positions, dtype=np.float64)
    if p.ndim != 1:
        raise ValueError(f"positions must be one-dimensional, got shape {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0.0) or np.any(p > length):
        raise ValueError(f"positions must lie in [0, {length}]")
    return p


def porosity_profile(
    centers,
    radii,
    box,
    positions,
    *,
    axis: str = "x",
    window: Window | None = None,
    kind: str = "plane",
    bin_width: float | None = None,
    order=None,
) -> np.ndarray:
    """Porosity at each position along ``axis``, inside the window's transverse rectangle.

    kind="plane": 1 - solid area fraction of the plane through the position (exact, no binning).
    kind="slab": 1 - solid volume fraction of the slab of width ``bin_width`` centred on the
    position, clipped to the box (a slab centred on a wall is half as wide).
    The default window is ``default_window`` (floor layers and rough top left out).
    ``order``: axis_order(centers, axis), if at hand (the same result, without sorting again).
    """
    if kind not in KINDS:
        raise ValueError(f"kind {kind!r} not in options: {', '.join(KINDS)}")
    dims = _box(box)
    c, r = _spheres(centers, radii)
    k = _axis_index(axis)
    p = _positions(positions, dims[k])
    if window is None:
        window = default_window(c, r, dims)
    u0, u1, v0, v1 = window.transverse(axis, dims)
    area = (u1 - u0) * (v1 - v0)
    s = _sorted_along(c, r, axis, order)
    if kind == "plane":
        if bin_width is not None:
            raise ValueError("bin_width applies to kind='slab' only")
        solid = _sections.plane_solid_areas(
            s.a, s.u, s.v, s.r, s.group_start, s.group_rmax, p, u0, u1, v0, v1
        )
        return 1.0 - solid / area
    if bin_width is None or not np.isfinite(bin_width) or bin_width <= 0.0:
        raise ValueError(f"kind='slab' needs a positive bin_width, got {bin_width!r}")
    lows = np.maximum(p - 0.5 * bin_width, 0.0)
    highs = np.minimum(p + 0.5 * bin_width, dims[k])
    solid = _sections.slab_solid_volumes(
        s.a, s.u, s.v, s.r, s.group_start, s.group_rmax, lows, highs, u0, u1, v0, v1
    )
    return 1.0 - solid / ((highs - lows) * area)


def solid_volume(centers, radii, bounds) -> float:
    """Exact solid volume inside the box region ``bounds`` [[x0, x1], [y0, y1], [z0, z1]]."""
    c, r = _spheres(centers, radii)
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (3, 2) or np.any(b[:, 1] <= b[:, 0]):
        raise ValueError(f"bounds must be [[x0, x1], [y0, y1], [z0, z1]] with lo < hi, got {b}")
    s = _sorted_along(c, r, "x")
    vol = _sections.slab_solid_volumes(
        s.a, s.u, s.v, s.r, s.group_start, s.group_rmax, b[0, :1], b[0, 1:], *b[1], *b[2]
    )
    return float(vol[0])


def band_solid_volumes(centers, radii, edges, rect, *, order=None) -> np.ndarray:
    """Exact solid volume in each band z from edges[k] to edges[k + 1] (ascending) inside the
    x-y rectangle rect ((x0, x1), (y0, y1)): one pass of the slab kernel along z. ``order``:
    axis_order(centers, "z"), if at hand."""
    c, r = _spheres(centers, radii)
    e = np.ascontiguousarray(edges, dtype=np.float64)
    (x0, x1), (y0, y1) = rect
    s = _sorted_along(c, r, "z", order)
    return _sections.slab_solid_volumes(s.a, s.u, s.v, s.r, s.group_start, s.group_rmax,
                                        e[:-1], e[1:], float(x0), float(x1), float(y0),
                                        float(y1))


def bulk_porosity(
    centers, radii, box, window: Window | None = None, margin: float | None = None
) -> float:
    """Porosity of the core of the window: at least ``margin`` from every wall, floor and top.

    ``margin`` defaults to 3 largest diameters; the top is the bed top max(z + r).
    """
    dims = _box(box)
    c, r = _spheres(centers, radii)
    if window is None:
        window = default_window(c, r, dims)
    if margin is None:
        margin = DEFAULT_MARGIN_DIAMETERS * 2.0 * float(r.max())
    b = window.bounds(dims)
    limits = np.array([[0.0, dims[0]], [0.0, dims[1]], [0.0, bed_top(c, r)]])
    core = np.column_stack(
        (np.maximum(b[:, 0], limits[:, 0] + margin), np.minimum(b[:, 1], limits[:, 1] - margin))
    )
    if np.any(core[:, 1] <= core[:, 0]):
        raise ValueError(f"no core left {margin} from walls, floor and top: {core.tolist()}")
    volume = float(np.prod(core[:, 1] - core[:, 0]))
    return 1.0 - solid_volume(c, r, core) / volume


def fraction_diameter(radii, fraction: int = 0) -> float:
    """Diameter of a size fraction: 0 the largest distinct radius, 1 the next, and so on."""
    distinct = np.unique(np.asarray(radii, dtype=np.float64))[::-1]
    if not 0 <= fraction < distinct.size:
        raise ValueError(f"fraction {fraction} not in 0..{distinct.size - 1}")
    return 2.0 * float(distinct[fraction])


@dataclass(frozen=True)
class FoldedProfile:
    """A profile averaged over two opposite walls, against the distance from the nearer one."""

    distance: np.ndarray
    values: np.ndarray
    diameter: float | None

    @property
    def distance_d(self) -> np.ndarray:
        """Distance from the wall in diameters of the chosen fraction."""
        if self.diameter is None:
            raise ValueError("no diameter known: pass radii= to fold")
        return self.distance / self.diameter


def fold(positions, values, length, *, radii=None, fraction: int = 0) -> FoldedProfile:
    """Average a profile from the two walls at 0 and ``length`` (the paper plots x up to 0.5).

    ``positions`` must be symmetric about length/2 (p and length - p both present, e.g. a
    linspace from 0 to length); ``values`` may hold several profiles along its last axis. The
    input stays unchanged; with ``radii`` the distances are also given in diameters of the
    chosen fraction (default the largest).
    """
    p = np.asarray(positions, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    if p.ndim != 1 or vals.shape[-1:] != p.shape:
        raise ValueError(f"values {vals.shape} must end with the positions' length {p.shape}")
    order = np.argsort(p, kind="stable")
    p = p[order]
    vals = vals[..., order]
    if not np.allclose(p + p[::-1], length, rtol=0.0, atol=1e-12 * length):
        raise ValueError("positions must be symmetric about length/2 to fold")
    half = (p.size + 1) // 2
    folded = 0.5 * (vals[..., :half] + vals[..., ::-1][..., :half])
    diameter = None if radii is None else fraction_diameter(radii, fraction)
    return FoldedProfile(distance=p[:half].copy(), values=folded, diameter=diameter)


def _default_tol(radii: np.ndarray, tol: float | None) -> float:
    if tol is None:
        return DEFAULT_CONTACT_TOL * 2.0 * float(radii.max()) if radii.size else 0.0
    if not np.isfinite(tol) or tol < 0.0:
        raise ValueError(f"tol must be finite and non-negative, got {tol!r}")
    return float(tol)


def cell_edge(extent: np.ndarray, size: float, limit: float) -> float:
    """Cell edge of at least size whose grid over extent has at most about limit cells.

    Coarsened only along the axes the bed spans more than one cell of (a thin layer has one
    cell in z: scaling all three edges alike would leave it with far more cells than limit)."""
    for _ in range(3):
        spans = extent / size
        cells = float(np.prod(np.maximum(spans, 1.0)))
        if cells <= limit:
            break
        size *= (cells / limit) ** (1.0 / max(1, int(np.count_nonzero(spans > 1.0))))
    return size


def contact_pairs(centers, radii, *, tol: float | None = None) -> np.ndarray:
    """Pairs (i, j), i < j, of spheres with gap |c_i - c_j| - r_i - r_j <= tol, sorted.

    ``tol`` defaults to 1e-9 largest diameters. One cell list per radius class keeps polydisperse
    beds linear in N.
    """
    c, r = _spheres(centers, radii)
    tol = _default_tol(r, tol)
    if r.size < 2:
        return np.zeros((0, 2), dtype=np.int64)
    cls, tops = _radius_classes(r)
    lo = c.min(axis=0)
    shifted = np.ascontiguousarray(c - lo)
    extent = np.maximum(shifted.max(axis=0), 0.0)
    grids = []
    for g, rmax in enumerate(tops):
        members = np.flatnonzero(cls == g).astype(np.int64)
        # cells no smaller than a contact reach, and not many more cells than members
        size = cell_edge(extent, 2.0 * rmax + tol, _CELLS_PER_SPHERE * members.size)
        dims = np.maximum(np.floor(extent / size), 1).astype(np.int64)
        cell = np.maximum(extent / dims, size)
        grid, start = _contacts.build_grid(shifted, members, cell, dims)
        grids.append((grid, start, cell, dims, float(rmax)))
    found = []
    for h, (queries, *_) in enumerate(grids):
        # each pair once: a sphere queries its own class and every smaller class; queries in
        # cell order (the grid's), so that neighbouring queries touch the same memory
        for g in range(h, len(grids)):
            grid, start, cell, dims, rmax = grids[g]
            found.append(
                _contacts.grid_contacts(
                    shifted, r, tol, queries, grid, start, cell, dims, rmax, g == h
                )
            )
    pairs = np.concatenate(found)
    # Sorted by (i, j) through the single key i n + j (exact in int64 for n < 3e9 spheres): one
    # integer sort instead of lexsort's two passes, 15 times faster.
    n = np.int64(r.size)
    keys = np.sort(pairs[:, 0] * n + pairs[:, 1])
    return np.column_stack(np.divmod(keys, n))


def wall_contacts(centers, radii, box, *, tol: float | None = None) -> dict[str, np.ndarray]:
    """Boolean mask per wall (the container's side walls, then "floor") of spheres within tol
    of it."""
    c, r = _spheres(centers, radii)
    tol = _default_tol(r, tol)
    touching = {name: gap <= tol for name, gap in _container(box).wall_gaps(c, r).items()}
    touching["floor"] = c[:, 2] - r <= tol
    return touching


def coordination_numbers(
    centers, radii, box, *, tol: float | None = None, walls: bool = True, pairs=None,
    sphere_contacts=None
) -> np.ndarray:
    """Geometric contacts of each sphere: other spheres, plus side walls and floor if ``walls``.

    ``pairs`` may pass the result of contact_pairs(centers, radii, tol=tol) computed already,
    or ``sphere_contacts`` the number of those pairs each sphere is in (packbed.check's
    report.contacts, for the default tol).
    """
    c, r = _spheres(centers, radii)
    if sphere_contacts is not None:
        counts = np.array(sphere_contacts, dtype=np.int64)
    else:
        if pairs is None:
            pairs = contact_pairs(c, r, tol=tol)
        counts = np.bincount(pairs.ravel(), minlength=r.size)
    if walls:
        for mask in wall_contacts(c, r, box, tol=tol).values():
            counts += mask
    return counts


def _inside(points: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    return np.all((points >= bounds[:, 0]) & (points <= bounds[:, 1]), axis=1)


def mean_coordination(
    centers,
    radii,
    box,
    *,
    window: Window | None = None,
    tol: float | None = None,
    walls: bool = True,
    pairs=None,
) -> float:
    """Mean coordination number of the spheres whose centres lie in the window (default window);
    ``pairs`` as for coordination_numbers."""
    dims = _box(box)
    c, r = _spheres(centers, radii)
    if window is None:
        window = default_window(c, r, dims)
    inside = _inside(c, window.bounds(dims))
    if not np.any(inside):
        raise ValueError("no sphere centre lies in the window")
    counts = coordination_numbers(c, r, dims, tol=tol, walls=walls, pairs=pairs)
    return float(np.mean(counts[inside]))


def wall_contact_density(
    centers, radii, box, *, window: Window | None = None, tol: float | None = None
) -> dict[str, float]:
    """n_w per side wall: spheres touching it with the contact point in the window's face, per area.

    The face of wall x0 or x1 is the window's y by z rectangle, of y0 or y1 its x by z rectangle.
    """
    dims = _box(box)
    c, r = _spheres(centers, radii)
    if window is None:
        window = default_window(c, r, dims)
    b = window.bounds(dims)
    touching = wall_contacts(c, r, dims, tol=tol)
    out = {}
    for wall in _container(dims).walls:
        name = wall.name
        k = AXES.index(wall.axis)
        others = [j for j in range(3) if j != k]
        face = b[others]
        in_face = _inside(c[:, others], face)
        area = float(np.prod(face[:, 1] - face[:, 0]))
        out[name] = float(np.count_nonzero(touching[name] & in_face)) / area
    return out


def status_fractions(status) -> dict[str, float]:
    """Fraction of spheres on the bottom, stuck (adhered) and rested on three supports."""
    s = np.asarray(status)
    if s.ndim != 1 or s.size == 0:
        raise ValueError("status must be a non-empty one-dimensional array")
    unknown = np.setdiff1d(s, list(STATUS_NAMES))
    if unknown.size:
        raise ValueError(f"unknown status codes {unknown.tolist()}, options: {STATUS_NAMES}")
    return {
        name: float(np.count_nonzero(s == code)) / s.size for code, name in STATUS_NAMES.items()
    }
