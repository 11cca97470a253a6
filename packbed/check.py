"""Verify a packing independently of the engine: no overlaps, inside the box, every sphere held.

The checks use only the final centres, radii, statuses and recorded supports, so they catch engine
errors rather than repeat them: overlaps from the analysis layer's cell lists (not the engine's
grids), containment by comparison with the walls, and static equilibrium by solving the force
balance on the recorded supports.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from packbed.kernels.container import box_walls
from packbed.packing import ON_BOTTOM, RESTED, STUCK, Packing
from packbed.profiles import contact_pairs

# Default tolerance, relative to the smaller radius (issue 2: 1e-9).
RELATIVE_TOL = 1e-9


@dataclass
class CheckReport:
    """Outcome of check(): ok is True when problems is empty; figures hold the worst values."""

    problems: list[str] = field(default_factory=list)
    figures: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems

    def raise_if_failed(self) -> None:
        if self.problems:
            raise AssertionError("packing check failed: " + "; ".join(self.problems))


def _support_geometry(packing: Packing, support_ids: np.ndarray, index: np.ndarray):
    """Unit normals and relative gaps of the given support ids of spheres `index` (walls < 0)."""
    c = packing.centers[index]
    r = packing.radii[index]
    normals = np.zeros((index.size, 3))
    gaps = np.zeros(index.size)
    wall_normals, wall_offsets = box_walls(packing.spec.box.lx, packing.spec.box.ly)
    is_sphere = support_ids >= 0
    s = support_ids[is_sphere]
    d = c[is_sphere] - packing.centers[s]
    dist = np.linalg.norm(d, axis=1)
    normals[is_sphere] = d / dist[:, None]
    gaps[is_sphere] = (dist - r[is_sphere] - packing.radii[s]) / np.minimum(
        r[is_sphere], packing.radii[s]
    )
    is_wall = (support_ids <= -2) & (support_ids >= -5)
    w = -2 - support_ids[is_wall]
    normals[is_wall] = wall_normals[w]
    gaps[is_wall] = (
        np.einsum("ij,ij->i", c[is_wall], wall_normals[w]) - wall_offsets[w] - r[is_wall]
    ) / r[is_wall]
    bad = ~(is_sphere | is_wall)
    gaps[bad] = np.inf
    return normals, gaps


def _overlaps(c: np.ndarray, r: np.ndarray, tol: float, pairs) -> tuple[int, float, int, int]:
    """Pairs overlapping by more than tol of the smaller radius: (count, worst, i, j of worst)."""
    if pairs is None:
        pairs = contact_pairs(c, r, tol=0.0)
    if pairs.size == 0:
        return 0, 0.0, -1, -1
    i, j = pairs[:, 0], pairs[:, 1]
    depth = (r[i] + r[j] - np.linalg.norm(c[i] - c[j], axis=1)) / np.minimum(r[i], r[j])
    k = int(np.argmax(depth))
    return int(np.count_nonzero(depth > tol)), max(float(depth[k]), 0.0), int(i[k]), int(j[k])


def check(packing: Packing, tol: float = RELATIVE_TOL, *, pairs=None) -> CheckReport:
    """Check the invariants of issue 2 on a packing and report every violation found.

    ``pairs`` may pass packbed.profiles.contact_pairs(centers, radii) with any tol >= 0, computed
    already for other figures: it holds every overlapping pair, which is all this needs.
    """
    report = CheckReport()
    c, r, n = packing.centers, packing.radii, packing.n_spheres
    box = packing.spec.box
    if n == 0:
        return report

    count, worst, i, j = _overlaps(c, r, tol, pairs)
    report.figures["worst_overlap"] = worst
    if count:
        report.problems.append(
            f"{count} overlapping pairs; worst {worst:.3g} of the smaller radius (spheres {i}, {j})"
        )

    slack = tol * r
    outside = (
        (c[:, 0] < r - slack)
        | (c[:, 0] > box.lx - r + slack)
        | (c[:, 1] < r - slack)
        | (c[:, 1] > box.ly - r + slack)
        | (c[:, 2] < r - slack)
        | (c[:, 2] > box.height - r + slack)
    )
    if outside.any():
        report.problems.append(
            f"{int(outside.sum())} spheres outside the container (first: {int(np.argmax(outside))})"
        )

    on_bottom = np.flatnonzero(packing.status == ON_BOTTOM)
    off_floor = np.abs(c[on_bottom, 2] - r[on_bottom]) > slack[on_bottom]
    if off_floor.any():
        report.problems.append(
            f"{int(off_floor.sum())} spheres marked 'bottom' not on the floor "
            f"(first: {int(on_bottom[np.argmax(off_floor)])})"
        )

    stuck = np.flatnonzero(packing.status == STUCK)
    _, gaps = _support_geometry(packing, packing.supports[stuck, 0], stuck)
    loose = np.abs(gaps) > tol
    if loose.any():
        report.problems.append(
            f"{int(loose.sum())} stuck spheres not touching the support they stuck to "
            f"(first: {int(stuck[np.argmax(loose)])})"
        )

    rested = np.flatnonzero(packing.status == RESTED)
    # All three supports of every rested sphere in one call: normals[sphere, support, xyz].
    normals, gaps = _support_geometry(
        packing, packing.supports[rested].ravel(), np.repeat(rested, 3)
    )
    normals = normals.reshape(rested.size, 3, 3)
    worst_gap = np.abs(gaps).reshape(rested.size, 3).max(axis=1, initial=0.0)
    untouched = worst_gap > tol
    if untouched.any():
        report.problems.append(
            f"{int(untouched.sum())} rested spheres not touching all three supports "
            f"(first: {int(rested[np.argmax(untouched)])})"
        )
    # Static equilibrium: gravity balanced by non-negative forces f along the three normals,
    # f_0 n_0 + f_1 n_1 + f_2 n_2 = e_z, by Cramer's rule (vectorised; np.linalg.solve on
    # 3 x 3 stacks took four times as long): f = ((n1 x n2)_z, (n2 x n0)_z, (n0 x n1)_z) / det.
    n0, n1, n2 = normals[:, 0], normals[:, 1], normals[:, 2]
    x12, x20, x01 = np.cross(n1, n2), np.cross(n2, n0), np.cross(n0, n1)
    det = np.einsum("ij,ij->i", n0, x12)
    solvable = np.abs(det) > 1e-14
    forces = np.full((rested.size, 3), -np.inf)
    forces[solvable] = (
        np.column_stack((x12[solvable, 2], x20[solvable, 2], x01[solvable, 2]))
        / det[solvable, None]
    )
    unstable = ~(forces.min(axis=1) >= -tol) & ~untouched
    report.figures["min_support_force"] = float(forces.min()) if rested.size else np.nan
    if unstable.any():
        report.problems.append(
            f"{int(unstable.sum())} rested spheres not statically stable on their supports "
            f"(first: {int(rested[np.argmax(unstable)])})"
        )

    unknown = ~np.isin(packing.status, [ON_BOTTOM, STUCK, RESTED])
    if unknown.any():
        report.problems.append(f"{int(unknown.sum())} spheres with an unknown status")
    return report
