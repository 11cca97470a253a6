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
