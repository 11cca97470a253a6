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


def test_check_catches_overlap_and_escape(mono_k0):
    """check() is not a rubber stamp: a moved sphere is reported."""
    broken = mono_k0.centers.copy()
    i = int(np.flatnonzero(mono_k0.supports[:, 0] >= 0)[100])
    j = int(mono_k0.supports[i, 0])
    broken[i] = mono_k0.centers[j] + 0.5 * (mono_k0.centers[i] - mono_k0.centers[j])
    from dataclasses import replace

    report = check(replace(mono_k0, centers=broken))
    assert not report.ok
    assert any("overlapping" in p for p in report.problems)
    escaped = mono_k0.centers.copy()
    escaped[5, 0] = -0.01
    assert any("outside" in p for p in check(replace(mono_k0, centers=escaped)).problems)
    lifted = mono_k0.centers.copy()
    k = int(np.flatnonzero(mono_k0.status == 2)[0])
    lifted[k, 2] += 1e-3
    problems = check(replace(mono_k0, centers=lifted)).problems
    assert any("not touching all three" in p for p in problems)


def test_check_and_coordination_reuse_a_contact_search(mono_k0):
    """The sweep runs one contact search for check() and the coordination numbers: the same
    figures as each searching on its own."""
    from packbed.check import check
    from packbed.profiles import contact_pairs, mean_coordination, packing_arrays

    pairs = contact_pairs(mono_k0.centers, mono_k0.radii)
    alone, shared = check(mono_k0), check(mono_k0, pairs=pairs)
    assert (alone.problems, alone.figures) == (shared.problems, shared.figures)
    c, r, box = packing_arrays(mono_k0)
    assert mean_coordination(c, r, box, pairs=pairs) == mean_coordination(c, r, box)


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
