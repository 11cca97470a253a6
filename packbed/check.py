"""Verify a packing independently of the engine: no overlaps, inside the box, every sphere held.

The checks use only the final centres, radii, statuses and recorded supports, so they catch engine
errors rather than repeat them: overlaps from cell lists of check's own (packbed.kernels.verify,
not the engine's grids), containment by comparison with the walls, and static equilibrium by
solving the force balance on the recorded supports. Every check runs in compiled loops, one pass
over the spheres and one scan of the cells per pair of size classes.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from packbed.kernels import verify as _verify
from packbed.packing import ON_BOTTOM, RESTED, STATUS_NAMES, Packing
from packbed.profiles import DEFAULT_CONTACT_TOL, cell_edge

# Default tolerance, relative to the smaller radius (issue 2: 1e-9).
RELATIVE_TOL = 1e-9
# Cells of a class's grid are at least a contact reach of the class (its largest diameter plus
# the contact tolerance) times this, so that rounding in the binning cannot put two touching
# spheres two cells apart, and number at most verify.CELLS_PER_SPHERE per sphere of the class.
_CELL_MARGIN = 1.0 + 1e-6
# What sphere_checks counts, in its order, and how each is reported.
_SPHERE_PROBLEMS = (
    "{n} spheres outside the container (first: {i})",
    f"{{n}} spheres marked '{STATUS_NAMES[ON_BOTTOM]}' not on the floor (first: {{i}})",
    "{n} stuck spheres not touching the support they stuck to (first: {i})",
    "{n} rested spheres not touching all three supports (first: {i})",
    "{n} rested spheres not statically stable on their supports (first: {i})",
    "{n} spheres with an unknown status",
)


@dataclass
class CheckReport:
    """Outcome of check(): ok is True when problems is empty; figures hold the worst values.

    contacts: the number of spheres touching each sphere, found by the overlap scan with the
    rule and default tolerance of packbed.profiles.contact_pairs (the same contacts), for the
    coordination numbers; None when the check stopped before the scan.
    """

    problems: list[str] = field(default_factory=list)
    figures: dict = field(default_factory=dict)
    contacts: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return not self.problems

    def raise_if_failed(self) -> None:
        if self.problems:
            raise AssertionError("packing check failed: " + "; ".join(self.problems))


def _classes(radii: np.ndarray) -> Iterator[np.ndarray]:
    """Sphere indices by radius class, largest first: a class holds the radii in (t / 2, t],
    t its largest radius (one pass over the radii per class, no sort; one class's indices held
    at a time)."""
    tops = [float(radii.max())]
    while True:
        smaller = radii[radii <= 0.5 * tops[-1]]
        if smaller.size == 0:
            break
        tops.append(float(smaller.max()))
    cls = np.searchsorted(-np.asarray(tops), -radii, side="right") - 1
    for g in range(len(tops)):
        yield np.flatnonzero(cls == g)


def _scan(c: np.ndarray, r: np.ndarray, tol: float, contact_tol: float):
    """Overlaps and contacts of every pair of spheres: (count of pairs overlapping by more than
    tol of the smaller radius, worst depth, i, j of the worst, contacts of each sphere).

    The worst depth is 0 (i = j = -1) when no pair overlaps at all. Contacts are pairs with a
    gap of at most contact_tol, found from the same centres shifted to start at 0 as
    profiles.contact_pairs finds them.
    """
    c = np.ascontiguousarray(c, dtype=np.float64)
    r = np.ascontiguousarray(r, dtype=np.float64)
    origin = c.min(axis=0)
    extent = c.max(axis=0) - origin
    grids = []
    for members in _classes(r):
        rmax = float(r[members].max())
        size = cell_edge(extent, (2.0 * rmax + contact_tol) * _CELL_MARGIN,
                          _verify.CELLS_PER_SPHERE * members.size)
        dims = np.maximum(np.floor(extent / size), 1).astype(np.int64)
        order, start = _verify.bin_class(c, origin, members, size, dims)
        counts = np.zeros(order.size, dtype=np.int64)
        grids.append((*_verify.gather_class(c, r, origin, order), order, counts, start, size,
                      dims, rmax))
    found = []
    for h, (qx, qy, qz, qr, qids, qcounts, start, _, dims, _) in enumerate(grids):
        found.append(_verify.scan_within(qx, qy, qz, qr, qids, start, dims, tol, contact_tol,
                                         qcounts))
        for gx, gy, gz, gr, gids, gcounts, gstart, size, gdims, rmax in grids[:h]:
            found.append(_verify.scan_across(qx, qy, qz, qr, qids, qcounts, gx, gy, gz, gr, gids,
                                             gstart, size, gdims, rmax, tol, contact_tol,
                                             gcounts))
    _, worst, i, j = max(found, key=lambda f: f[1])
    contacts = np.zeros(r.size, dtype=np.int64)
    for grid in grids:
        contacts[grid[4]] = grid[5]
    return sum(int(f[0]) for f in found), float(worst), int(i), int(j), contacts


def check(packing: Packing, tol: float = RELATIVE_TOL) -> CheckReport:
    """Check the invariants of issue 2 on a packing and report every violation found."""
    report = CheckReport()
    c, r, n = packing.centers, packing.radii, packing.n_spheres
    if n == 0:
        report.contacts = np.zeros(0, dtype=np.int64)
        return report
    finite = np.isfinite(c).all(axis=1) & np.isfinite(r) & (r > 0.0)
    if not finite.all():
        report.problems.append(f"{int(n - finite.sum())} spheres with a non-finite centre or a "
                               f"radius not positive (first: {int(np.argmin(finite))})")
        return report

    count, worst, i, j, report.contacts = _scan(
        c, r, tol, DEFAULT_CONTACT_TOL * 2.0 * float(r.max()))
    report.figures["worst_overlap"] = worst
    if count:
        report.problems.append(
            f"{count} overlapping pairs; worst {worst:.3g} of the smaller radius (spheres {i}, {j})"
        )

    dims, wall_normals, wall_offsets = packing.spec.box.kernel_arrays()
    found = np.zeros((len(_SPHERE_PROBLEMS), 2), dtype=np.int64)
    smallest = _verify.sphere_checks(
        np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1]),
        np.ascontiguousarray(c[:, 2]), np.ascontiguousarray(r, dtype=np.float64),
        np.ascontiguousarray(packing.status), np.ascontiguousarray(packing.supports),
        dims, wall_normals, wall_offsets, float(tol), found)
    rested = np.count_nonzero(packing.status == RESTED)
    report.figures["min_support_force"] = float(smallest) if rested else np.nan
    for message, (count, first) in zip(_SPHERE_PROBLEMS, found, strict=True):
        if count:
            report.problems.append(message.format(n=int(count), i=int(first)))
    return report
