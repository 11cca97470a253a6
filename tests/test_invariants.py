"""Invariants of issue 2 on random packings: no overlaps, inside the box, every sphere held."""

import numpy as np
import pytest
from engine_helpers import make_packing

from packbed.check import check

CASES = {
    "mono": {"radii": (0.03,), "fractions": (1.0,), "box": (0.5, 0.5, 0.5)},
    "binary-10": {"radii": (0.05, 0.005), "fractions": (0.76, 0.24), "box": (0.4, 0.4, 0.25)},
    "four-fraction": {
        "radii": (0.05, 0.005, 0.0025, 0.05 / 30),
        "fractions": (0.25,) * 4,
        "box": (0.2, 0.2, 0.12),
    },
}


@pytest.mark.parametrize("k", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("case", sorted(CASES))
def test_packing_passes_every_check(case, k):
    packing = make_packing(k=k, seed=7, **CASES[case])
    assert packing.n_spheres > 100
    assert packing.stop_reason == "bed_full"
    report = check(packing)
    assert report.ok, report.problems
    assert report.figures["worst_overlap"] < 1e-9
    counts = packing.status_counts()
    assert sum(counts.values()) == packing.n_spheres
    if k == 1.0:
        assert counts["rested"] == 0  # ballistic: everything sticks or lands on the floor
    if k == 0.0:
        assert counts["stuck"] == 0
    assert packing.counters["events"] >= packing.n_spheres


def _planted(packing, defect):
    """A copy of a real packing with one defect planted in it, and the words check() must use."""
    from dataclasses import replace

    c, r = packing.centers.copy(), packing.radii
    rested = np.flatnonzero(packing.status == 2)
    fine = int(np.argmin(r))
    if defect == "overlap within a class":  # a coarse sphere sunk into its coarse support
        support = packing.supports[:, 0]
        i = int(np.flatnonzero((support >= 0) & (r == r.max()) & (r[support] == r.max()))[5])
        j = int(support[i])
        c[i] = c[j] + 0.5 * (c[i] - c[j])
        return replace(packing, centers=c), "overlapping pairs"
    if defect == "overlap across classes":  # a fine sunk into the largest sphere
        big = int(np.argmax(r))
        c[fine] = c[big] + (r[big] + 0.5 * r[fine]) * np.array([0.0, 0.0, 1.0])
        return replace(packing, centers=c), "overlapping pairs"
    if defect == "outside the box":
        c[fine, 1] = packing.spec.box.ly - 0.5 * r[fine]
        return replace(packing, centers=c), "outside the container"
    if defect == "lifted off its supports":
        c[rested[0], 2] += 1e-3 * r[rested[0]]
        return replace(packing, centers=c), "not touching all three"
    if defect == "not a number":
        c[fine, 0] = np.nan
        return replace(packing, centers=c), "non-finite centre"
    if defect == "off the floor":
        bottom = int(np.flatnonzero(packing.status == 0)[0])
        c[bottom, 2] += 1e-3 * r[bottom]
        return replace(packing, centers=c), "not on the floor"
    if defect == "unstable on its supports":
        k, triple = _unstable_triple(packing)
        supports = packing.supports.copy()
        supports[k] = triple
        return replace(packing, supports=supports), "not statically stable"
    raise ValueError(defect)


def _unstable_triple(packing):
    """(k, supports) of a rested sphere k and three spheres it touches that cannot hold it: two
    of its own supports and a sphere resting on it, whose contact pushes it down. Found with
    np.linalg.solve on the contact normals (the test's own force balance)."""
    c = packing.centers
    rested = np.flatnonzero(packing.status == 2)
    for u in rested:
        for k in packing.supports[u]:
            if k < 0 or packing.status[k] != 2 or min(packing.supports[k][:2]) < 0:
                continue
            triple = np.array([*packing.supports[k][:2], u])
            normals = c[k] - c[triple]
            normals /= np.linalg.norm(normals, axis=1)[:, None]
            forces = np.linalg.solve(normals.T, np.array([0.0, 0.0, 1.0]))
            if forces.min() < -0.1:
                return int(k), triple
    raise AssertionError("no sphere to make unstable")


DEFECTS = ("overlap within a class", "overlap across classes", "outside the box",
           "lifted off its supports", "off the floor", "unstable on its supports", "not a number")


@pytest.mark.parametrize("defect", DEFECTS)
def test_check_catches_a_planted_defect(binary_bed, defect):
    """check() is not a rubber stamp: each planted defect in a real two-class bed is reported,
    and the bed without it passes."""
    assert check(binary_bed).ok
    broken, words = _planted(binary_bed, defect)
    problems = check(broken).problems
    assert len(problems) >= 1
    assert any(words in p for p in problems), problems


def _three_point_bed(azimuths_deg):
    """A sphere of radius 0.1 at (0.5, 0.5, 0.2) on three floor spheres of radius 0.1 whose
    contact normals lean 60 degrees from the vertical at the given azimuths."""
    from packbed.packing import ON_BOTTOM, RESTED, DiscreteSizes, Packing, PackingSpec

    top, radius, theta = np.array([0.5, 0.5, 0.2]), 0.1, np.radians(60.0)
    phi = np.radians(np.asarray(azimuths_deg, dtype=float))
    normals = np.column_stack((np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                               np.full(3, np.cos(theta))))
    supports = top - 2.0 * radius * normals  # centres at z = 0.2 - 0.2 cos 60 = 0.1: on the floor
    return Packing(
        spec=PackingSpec(sizes=DiscreteSizes((radius,), (1.0,))),
        centers=np.vstack((supports, top)), radii=np.full(4, radius),
        size_class=np.zeros(4, dtype=np.int64),
        status=np.array([ON_BOTTOM] * 3 + [RESTED], dtype=np.int8),
        supports=np.array([[-1, -1, -1]] * 3 + [[0, 1, 2]], dtype=np.int64),
        stop_reason="built by hand", seconds=0.0, counters={},
    )


def test_check_solves_the_force_balance_on_three_supports():
    """Normals spread round the vertical hold the sphere, each with 1 / (3 cos 60) = 2/3 of its
    weight; normals all on one side (azimuths within half a turn) cannot."""
    stable = check(_three_point_bed([0.0, 120.0, 240.0]))
    assert stable.ok, stable.problems
    assert stable.figures["min_support_force"] == pytest.approx(2.0 / 3.0, rel=1e-12)
    unstable = check(_three_point_bed([0.0, 80.0, 160.0]))
    assert unstable.problems == [
        "1 rested spheres not statically stable on their supports (first: 3)"
    ]
    assert unstable.figures["min_support_force"] < 0.0


def test_overlap_scan_against_brute_force():
    """check's cell lists find every overlapping pair of a random four-class set (overlaps within
    and across classes, a sparse coarse class): the count beyond tol and the worst depth of an
    all-pairs computation; and the contacts of each sphere are those of profiles.contact_pairs."""
    from packbed.check import _scan
    from packbed.profiles import contact_pairs

    rng = np.random.default_rng(5)
    r = rng.choice([0.06, 0.03, 0.011, 0.004], size=1500, p=[0.02, 0.08, 0.3, 0.6])
    c = rng.uniform(0.0, 1.0, (r.size, 3)) * np.array([1.0, 0.7, 0.3])
    d = np.linalg.norm(c[:, None] - c[None], axis=2)
    depth = (r[:, None] + r[None] - d) / np.minimum(r[:, None], r[None])
    i, j = np.triu_indices(r.size, 1)
    for tol, contact_tol in ((1e-9, 1e-10), (0.2, 0.01)):
        count, worst, wi, wj, contacts = _scan(c, r, tol, contact_tol)
        assert count == np.count_nonzero(depth[i, j] > tol) > 100
        assert worst == pytest.approx(depth[i, j].max(), rel=1e-12)
        assert depth[wi, wj] == pytest.approx(worst, rel=1e-12)
        pairs = contact_pairs(c, r, tol=contact_tol)
        np.testing.assert_array_equal(contacts, np.bincount(pairs.ravel(), minlength=r.size))


def test_check_counts_the_contacts_of_contact_pairs(binary_bed):
    """The contacts check() reports for the coordination numbers are profiles' own."""
    from packbed.profiles import contact_pairs

    pairs = contact_pairs(binary_bed.centers, binary_bed.radii)
    np.testing.assert_array_equal(check(binary_bed).contacts,
                                  np.bincount(pairs.ravel(), minlength=binary_bed.n_spheres))
