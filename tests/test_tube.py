"""The tube in the engine (issue 14): beds that pass check(), the degenerate rests a curved wall
brings, reproducibility, and the container's Python side."""

import dataclasses
import math

import numpy as np
import pytest

from packbed.check import check
from packbed.container import NO_SUPPORT, TUBE_WALLS
from packbed.packing import (
    ON_BOTTOM,
    RESTED,
    DiscreteSizes,
    PackingSpec,
    Tube,
    build_packing,
    drop_sphere,
)
from packbed.params import ParameterError, parameters

WALL = TUBE_WALLS[0].contact_id


def _tube_bed(ratio, radii, n, seed=1, height=0.6):
    """A bed of n spheres (equal volume fractions) in a tube of D = ratio times the largest
    diameter."""
    fractions = tuple(1.0 / len(radii) for _ in radii)
    spec = PackingSpec(sizes=DiscreteSizes(tuple(radii), fractions),
                       box=Tube(diameter=ratio * 2.0 * max(radii), height=height), max_spheres=n)
    return build_packing(spec, np.random.default_rng(seed))


def _cradled(packing):
    """Indices of the spheres rested on the wall and one sphere (the third support unused)."""
    s = packing.supports
    return np.flatnonzero((packing.status == RESTED) & (s[:, 2] == NO_SUPPORT))


@pytest.mark.parametrize(("ratio", "radii", "n"), [
    (2.05, (0.05,), 40), (3.0, (0.05,), 80), (5.0, (0.05,), 150), (20.0, (0.02,), 400),
    (2.05, (0.05, 0.0125), 200), (3.0, (0.05, 0.02), 200), (5.0, (0.05, 0.025), 200),
    (20.0, (0.02, 0.01), 400),
])
def test_tube_beds_pass_check(ratio, radii, n):
    """No overlap, every sphere inside the tube and held: for narrow (a column), middling and
    wide tubes, one size and two; the wall carries spheres in every one of them."""
    packing = _tube_bed(ratio, radii, n)
    report = check(packing)
    assert report.ok, report.problems
    assert packing.n_spheres > 10
    on_wall = np.abs(packing.spec.box.wall_gaps(packing.centers, packing.radii)["tube"]) < 1e-9
    assert np.count_nonzero(on_wall) > 0.2 * packing.n_spheres or ratio > 4
    assert (packing.supports == WALL).any()


def test_a_sphere_on_the_apex_of_a_wall_sphere_slides_down_the_groove():
    """A sphere that lands on the apex of a sphere touching the wall touches the wall too, with a
    wall force zero within rounding. Releasing the wall there sent it along the support alone,
    whose arc curves back into the wall: blocked, with no motion left, and the packing failed
    (jobs/tube-dd.yaml, D/d = 20, replica 63, sphere 3632). The wall holds it along the groove,
    where its force grows."""
    spec = PackingSpec(sizes=DiscreteSizes((0.5,), (1.0,)), box=Tube(diameter=20.0, height=24.0),
                       max_spheres=3640)
    packing = build_packing(spec, np.random.default_rng(np.random.SeedSequence([2016, 4, 63])))
    assert packing.n_spheres == 3640
    report = check(packing)
    assert report.ok, report.problems


def test_a_tube_refuses_a_sphere_as_wide_as_itself_and_the_inertial_model():
    """A sphere of the tube's diameter would touch its wall along a whole circle (every such
    packing failed at its second sphere); the inertial model knows plane walls only (it hung)."""
    with pytest.raises(ParameterError, match=r"sizes\.radii: 0\.5 .*narrower than the tube"):
        PackingSpec(sizes=DiscreteSizes((0.5,), (1.0,)), box=Tube(diameter=1.0, height=5.0))
    with pytest.raises(ParameterError, match=r"motion: .*quasistatic in a tube"):
        PackingSpec(sizes=DiscreteSizes((0.1,), (1.0,)), box=Tube(diameter=1.0, height=5.0),
                    motion="inertial")


def test_column_rests_on_wall_and_one_sphere_at_the_groove_bottom():
    """D/d close to 2: the second sphere rolls off the first to the wall and down their groove
    to its lowest point, across the axis from the first, and rests there on two supports."""
    tube = Tube(diameter=0.21, height=1.0)
    first = drop_sphere(np.zeros((0, 3)), np.zeros(0), 0.05, 0.1, 0.12, box=tube)
    assert first.status == ON_BOTTOM
    second = drop_sphere(first.center[None, :], [0.05], 0.05, 0.105, 0.1, box=tube)
    assert second.status == RESTED
    assert set(second.supports) == {0, WALL}
    axis = np.array(tube.axis)
    e = first.center[:2] - axis
    f = second.center[:2] - axis
    assert e @ f < 0.0
    assert abs(e[0] * f[1] - e[1] * f[0]) <= 1e-9 * np.linalg.norm(e) * np.linalg.norm(f)
    assert np.linalg.norm(second.center - first.center) == pytest.approx(0.1, abs=1e-12)
    assert tube.wall_gaps(second.center[None, :], [0.05])["tube"][0] == pytest.approx(
        0.0, abs=1e-12)


def test_sphere_rests_on_the_wall_and_two_wall_spheres():
    """Two spheres on the floor against the wall, a gap between them: a third dropped between
    them rolls in their groove to the wall and rests on the wall and both."""
    tube = Tube(diameter=1.0, height=1.0)
    rw = 0.5 - 0.1
    alpha = math.asin(0.11 / rw)  # chord 0.22: 0.02 between the two
    centers = np.array([[0.5 + rw * math.cos(a), 0.5 + rw * math.sin(a), 0.1]
                        for a in (alpha, -alpha)])
    drop = drop_sphere(centers, [0.1, 0.1], 0.1, 0.895, 0.5, box=tube)  # wallward of their middle
    assert drop.status == RESTED
    assert set(drop.supports) == {0, 1, WALL}
    assert tube.wall_gaps(drop.center[None, :], [0.1])["tube"][0] == pytest.approx(0.0, abs=1e-12)


def test_a_sphere_on_the_wall_alone_falls():
    """A sphere touching only the vertical wall is not held: it falls along it to the floor."""
    tube = Tube(diameter=1.0, height=1.0)
    drop = drop_sphere(np.zeros((0, 3)), np.zeros(0), 0.1, 0.9, 0.5, box=tube)
    assert drop.status == ON_BOTTOM
    assert tuple(drop.center) == pytest.approx((0.9, 0.5, 0.1))


def test_same_seed_same_tube_packing_and_entries_inside_the_disc():
    a = _tube_bed(3.0, (0.05, 0.02), 120, seed=5)
    b = _tube_bed(3.0, (0.05, 0.02), 120, seed=5)
    c = _tube_bed(3.0, (0.05, 0.02), 120, seed=6)
    assert np.array_equal(a.centers, b.centers)
    assert np.array_equal(a.supports, b.supports)
    assert not np.array_equal(a.centers[:20], c.centers[:20])
    assert a.spec.box.contains(a.centers, a.radii, 1e-9).all()


def test_check_refuses_a_two_support_rest_off_the_groove_bottom():
    """A sphere recorded as rested on the wall and one sphere passes only at the lowest point of
    their groove: the same sphere turned about the support to the other side fails."""
    packing = _tube_bed(2.05, (0.05,), 40, seed=2)
    cradled = _cradled(packing)
    assert cradled.size > 0
    i = int(cradled[0])
    support = int(packing.supports[i, 0] if packing.supports[i, 0] >= 0 else packing.supports[i, 1])
    centers = packing.centers.copy()
    # Onto the support's own side of the axis: the top of the groove curve, touching both still.
    ax, ay = packing.spec.box.axis
    c = centers[support]
    rw = 0.5 * packing.spec.box.diameter - packing.radii[i]
    phi_c = math.atan2(c[1] - ay, c[0] - ax)
    d2 = (rw - math.hypot(c[0] - ax, c[1] - ay)) ** 2
    z = c[2] + math.sqrt((packing.radii[i] + packing.radii[support]) ** 2 - d2)
    centers[i] = ax + rw * math.cos(phi_c), ay + rw * math.sin(phi_c), z
    keep = np.arange(packing.n_spheres) <= i
    moved = dataclasses.replace(
        packing, centers=centers[keep], radii=packing.radii[keep],
        size_class=packing.size_class[keep], status=packing.status[keep],
        supports=packing.supports[keep])
    report = check(moved)
    assert not report.ok
    assert any("rested spheres" in p for p in report.problems), report.problems
    assert check(dataclasses.replace(moved, centers=packing.centers[keep])).ok


def test_tube_parameters_and_checks():
    """The tube is the box block's variant: its parameters have key paths of their own, its
    area and volume are a disc's, and a sphere wider than the tube is refused."""
    tube = Tube(diameter=0.4, height=0.5)
    spec = PackingSpec(sizes=DiscreteSizes((0.05,), (1.0,)), box=tube)
    keys = {path for path, _, _ in parameters(spec)}
    assert {"box.tube.diameter", "box.tube.height"} <= keys
    assert tube.cross_section_area == pytest.approx(math.pi * 0.04)
    assert tube.volume == pytest.approx(math.pi * 0.04 * 0.5)
    assert tube.wall_gaps([[0.2, 0.2, 0.1], [0.35, 0.2, 0.1]], [0.05, 0.05])["tube"] == (
        pytest.approx([0.15, 0.0], abs=1e-15))
    with pytest.raises(ParameterError, match=r"sizes\.radii"):
        PackingSpec(sizes=DiscreteSizes((0.25,), (1.0,)), box=tube)
    with pytest.raises(ParameterError, match=r"box\.tube\.diameter"):
        Tube(diameter=-1.0, height=1.0)
