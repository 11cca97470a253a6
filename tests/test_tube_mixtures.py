"""check() on the paper's mixtures in tubes (issue 14): binary r1/r2 = 10 with 24 vol% fines and
four fractions r1/r2 = 10, r1/r3 = 20, r1/r4 = 30 in equal volume fractions, K = 0, for
D/d = 3, 5 and 20 (d the largest diameter). The full beds of scripts/tube_mixture_checks.py take
up to a minute; these are their small versions (whole beds where they are small, else the first
spheres of one), under 10 s together."""

import numpy as np
import pytest

from packbed.check import check
from packbed.packing import ConstantAdhesion, DiscreteSizes, PackingSpec, Tube, build_packing

R1 = 0.05
BINARY = ((R1, R1 / 10), (0.76, 0.24))
FOUR = ((R1, R1 / 10, R1 / 20, R1 / 30), (0.25, 0.25, 0.25, 0.25))


def _bed(mixture, ratio, height_d, max_spheres, seed):
    radii, fractions = mixture
    d = 2.0 * R1
    spec = PackingSpec(sizes=DiscreteSizes(radii, fractions),
                       box=Tube(diameter=round(ratio * d, 12), height=round(height_d * d, 12)),
                       adhesion=ConstantAdhesion(0.0), max_spheres=max_spheres)
    return build_packing(spec, np.random.default_rng(seed))


@pytest.mark.parametrize(("mixture", "ratio", "height_d", "max_spheres", "seed"), [
    (BINARY, 3.0, 3.0, None, 1),
    (BINARY, 5.0, 3.0, None, 1),
    (BINARY, 20.0, 3.0, None, 2),
    (FOUR, 3.0, 3.0, None, 1),
    (FOUR, 5.0, 3.0, 60000, 2),
    (FOUR, 20.0, 2.0, 100000, 1),
], ids=["binary-3", "binary-5", "binary-20", "four-3", "four-5-first-60000",
        "four-20-first-100000"])
def test_mixture_beds_in_tubes_pass_check(mixture, ratio, height_d, max_spheres, seed):
    """No overlap, every sphere inside the tube and held; spheres of several sizes on the wall."""
    packing = _bed(mixture, ratio, height_d, max_spheres, seed)
    report = check(packing)
    assert report.ok, report.problems
    if max_spheres is None:
        assert packing.stop_reason == "bed_full"
        assert np.all(np.bincount(packing.size_class) > 0)  # every size is in a whole bed
    else:
        assert packing.n_spheres == max_spheres
    gaps = packing.spec.box.wall_gaps(packing.centers, packing.radii)["tube"]
    on_wall = np.abs(gaps) <= 1e-9 * 2.0 * R1
    assert np.unique(packing.size_class[on_wall]).size >= 2


def test_a_finest_sphere_met_in_a_wall_groove_rests_on_all_three_supports():
    """The four-fraction bed of D/d = 5, seed 1, failed check() at sphere 16653 (r = 0.05/30):
    it met sphere 15676 in the groove of the wall and sphere 7193 where the groove path turns
    vertical, 6.0e-10 = 3.6e-7 r short of it (one float step of the path's azimuth), and rested
    on the wall, sphere 56 and 15676 with that gap. Such a meeting is now moved onto all three
    (deposition.close_gaps, counted as groove_gaps_closed); the first 16,654 spheres of the bed
    reproduce it in half a second."""
    packing = _bed(FOUR, 5.0, 3.0, 16654, 1)
    report = check(packing)
    assert report.ok, report.problems
    assert packing.counters["groove_gaps_closed"] >= 1
    c, r = packing.centers, packing.radii
    for j in packing.supports[16653]:
        if j >= 0:
            gap = np.linalg.norm(c[16653] - c[j]) - r[16653] - r[j]
            assert abs(gap) <= 1e-12 * r[16653], (j, gap / r[16653])
