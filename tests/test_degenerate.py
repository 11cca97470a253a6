"""Degenerate geometry the engine must get right (issue 2): ties, wall planes, flat wedges."""

import math

import numpy as np
import pytest
from engine_helpers import interpreted

from packbed.check import check
from packbed.container import BOX_WALLS
from packbed.kernels.container import wall_index
from packbed.kernels.deposition import REST_SHIFT_MAX, close_gaps
from packbed.packing import (
    ON_BOTTOM,
    RESTED,
    STUCK,
    Box,
    ConstantAdhesion,
    DiscreteSizes,
    Packing,
    PackingSpec,
    build_packing,
    drop_sphere,
)

R = 0.05


def _gap(a, b, ra=R, rb=R):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) - ra - rb


def test_landing_exactly_on_top_rolls_off_in_a_random_direction():
    """An exact head-on landing is an unstable equilibrium: it is left in a random direction."""
    bed = [[0.5, 0.5, R]]
    ends = []
    for seed in range(4):
        drop = drop_sphere(bed, [R], R, 0.5, 0.5, rng=np.random.default_rng(seed))
        assert drop.status == ON_BOTTOM
        assert drop.center[2] == pytest.approx(R)
        # It rolled down the sphere and left it at the equator: lands 2R away horizontally.
        assert math.hypot(drop.center[0] - 0.5, drop.center[1] - 0.5) == pytest.approx(2 * R)
        ends.append(tuple(np.round(drop.center, 12)))
    assert len(set(ends)) == 4  # a random direction each time
    again = drop_sphere(bed, [R], R, 0.5, 0.5, rng=np.random.default_rng(0))
    assert tuple(np.round(again.center, 12)) == ends[0]  # and the same for the same seed


def test_wall_plane_tie_rolls_away_from_the_wall():
    """All three centres in the wall plane x = R: the wall carries no load, the sphere rolls off.

    On two touching-the-wall spheres 1.2 diameters apart, a sphere dropped in the wall plane would
    balance in 2-D, but the balance is unstable against leaving the wall (the wall cannot pull), so
    it rolls in the groove of the two away from the wall down to the floor.
    """
    bed = [[R, 0.5 - 1.2 * R, R], [R, 0.5 + 1.2 * R, R]]
    drop = drop_sphere(bed, [R, R], R, R, 0.5)
    assert drop.status == ON_BOTTOM
    assert drop.center[0] > R  # left the wall, never went through it
    assert drop.center[2] == pytest.approx(R)
    for b in bed:
        assert _gap(drop.center, b) == pytest.approx(0.0, abs=1e-12)


def test_wall_plane_row_built_by_drops_stays_valid():
    """Many spheres dropped exactly in a wall plane (ties at every contact) make a valid bed."""
    rng = np.random.default_rng(3)
    box = Box(0.3, 0.8, 0.5)
    centers, status, supports = [], [], []
    for _ in range(200):
        y = R + (box.ly - 2 * R) * rng.random()
        drop = drop_sphere(
            np.array(centers).reshape(-1, 3), np.full(len(centers), R), R, R, y, box=box, rng=rng
        )
        if drop.center[2] + R > box.height:
            break
        centers.append(drop.center)
        status.append(drop.status)
        supports.append(list(drop.supports) + [-1] * (3 - len(drop.supports)))
    n = len(centers)
    assert n > 30
    packing = Packing(
        spec=PackingSpec(sizes=DiscreteSizes((R,), (1.0,)), box=box),
        centers=np.array(centers),
        radii=np.full(n, R),
        size_class=np.zeros(n, np.int16),
        status=np.array(status, np.int8),
        supports=np.array(supports, np.int32),
        stop_reason="test",
        seconds=0.0,
        counters={},
    )
    report = check(packing)
    assert report.ok, report.problems


@pytest.mark.parametrize(("scale", "falls_through"), [(1 - 1e-7, False), (1 + 1e-7, True)])
def test_near_coplanar_three_support_wedge(scale, falls_through):
    """Three floor spheres whose pocket is just too narrow (rest, nearly flat wedge) or just wide
    enough (the sphere drops through to the floor)."""
    circum = 2 * R * scale  # distance from the pocket axis to each support centre
    bed = [
        [0.5 + circum * math.cos(a), 0.5 + circum * math.sin(a), R]
        for a in (0.1, 0.1 + 2 * math.pi / 3, 0.1 + 4 * math.pi / 3)
    ]
    drop = drop_sphere(bed, [R] * 3, R, 0.5 + 1e-4, 0.5 - 2e-4)
    if falls_through:
        assert drop.status == ON_BOTTOM
        assert drop.center[2] == pytest.approx(R)
    else:
        assert drop.status == RESTED
        assert sorted(drop.supports) == [0, 1, 2]
        assert R < drop.center[2] < R + 1e-3
    for b in bed:
        assert _gap(drop.center, b) > -1e-12


def test_sticks_at_first_touch_with_k_one():
    """K = 1 is ballistic deposition: the sphere stays where it first touches."""
    bed = [[0.5, 0.5, R]]
    drop = drop_sphere(bed, [R], R, 0.5 + 1.5 * R, 0.5, adhesion=ConstantAdhesion(1.0))
    assert drop.supports == (0,)
    assert drop.center[0] == pytest.approx(0.5 + 1.5 * R)
    assert _gap(drop.center, bed[0]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("k", "offset", "stuck"), [(0.5, 0.9, True), (0.5, 1.1, False)])
def test_adhesion_threshold_is_sin_theta_le_k(k, offset, stuck):
    """First touch at horizontal offset o * R from a sphere of equal size: sin(theta) = o / 2."""
    bed = [[0.5, 0.5, R]]
    drop = drop_sphere(bed, [R], R, 0.5 + offset * R, 0.5, adhesion=ConstantAdhesion(k))
    assert (drop.center[2] > R + 1e-9) == stuck


def test_marginal_wall_load_rolls_in_the_groove():
    """A sphere nearly on top of a support and touching a side wall with a load of 1e-10 weights.

    Rolling on the sphere alone pushes into the wall (rate 7.8e-11, beyond SEPARATION_TOL) and the
    wall's force is below FORCE_TOL: the groove must still be chosen, or the sphere cannot move
    (seen in the binary bed below, sphere 210783, at the wall y = 0).
    """
    from packbed.kernels.geometry import SEPARATION_TOL, TWO_SUPPORTS, solve_supports

    sphere = np.array([-0.062505839745, -7.8e-11, 0.998044598201])
    normals = np.array([sphere / np.linalg.norm(sphere), [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    m, a0, a1, _, f0, f1, _, dx, dy, dz = solve_supports(normals, 2)
    assert (m, a0, a1) == (TWO_SUPPORTS, 0, 1)
    assert f0 > 0.0
    assert f1 > 0.0
    assert np.all(normals[:2] @ [dx, dy, dz] >= -SEPARATION_TOL)


@pytest.mark.parametrize(
    ("seed", "n_spheres"),
    [
        # stalled at a side wall (sphere 210,783); passed into a grazed support (sphere 4,721)
        (3, 211_000),
        # passed into a support it left at 1e-7 of its curvature (sphere 13,862, 1.3 % overlap)
        (np.random.SeedSequence([2016, 0, 2]), 14_000),
        # stalled: an arc along the wall y = 0 drifting by 1e-10 closed on it at s = 0 (95,413)
        (np.random.SeedSequence([2016, 0, 6]), 96_000),
    ],
)
def test_binary_beds_that_once_failed_now_pass_check(seed, n_spheres):
    """Binary r1/r2 = 10, 24 % fines, K = 0 (the paper's Fig. 4): fines at the walls and in
    near-coplanar wedges, each case of which once stalled or overlapped."""
    spec = PackingSpec(sizes=DiscreteSizes((0.05, 0.005), (0.76, 0.24)), box=Box(),
                       adhesion=ConstantAdhesion(0.0), max_spheres=n_spheres)
    packing = build_packing(spec, np.random.default_rng(seed))
    assert packing.n_spheres == n_spheres
    check(packing).raise_if_failed()


def _packing_of(centers, radii, status, supports, box):
    """A Packing made by hand from drops, for check()."""
    n = len(radii)
    return Packing(
        spec=PackingSpec(sizes=DiscreteSizes((max(radii),), (1.0,)), box=box),
        centers=np.asarray(centers, dtype=float),
        radii=np.asarray(radii, dtype=float),
        size_class=np.zeros(n, dtype=np.int16),
        status=np.asarray(status, dtype=np.int8),
        supports=np.asarray(supports, dtype=np.int32),
        stop_reason="max_spheres",
        seconds=0.0,
        counters={},
    )


def _with_drop(bed, radii, drop, r, box):
    """check() of the bed (all on the floor) plus the dropped sphere."""
    n = len(bed)
    supports = [[-1, -1, -1]] * n + [list(drop.supports) + [-1] * (3 - len(drop.supports))]
    return check(
        _packing_of(
            [*bed, drop.center], [*radii, r], [ON_BOTTOM] * n + [drop.status], supports, box
        )
    )


def test_sphere_on_a_square_of_four_rests_statically_indeterminate():
    """Issue 8: dropped over the centre of a square of four touching spheres it touches all four at
    once; every three of them hold it with one force zero, all four with positive forces. It
    used to trade one support for another until the event budget ran out."""
    r = 0.01
    bed = [[0.3, 0.5, r], [0.32, 0.5, r], [0.3, 0.52, r], [0.32, 0.52, r]]
    drop = drop_sphere(bed, [r] * 4, r, 0.31, 0.51)
    assert drop.status == RESTED
    np.testing.assert_allclose(drop.center, [0.31, 0.51, r + math.sqrt(2.0) * r], atol=1e-15)
    assert len(drop.supports) == 3
    for b in bed:
        assert _gap(drop.center, b, r, r) == pytest.approx(0.0, abs=1e-15)
    _with_drop(bed, [r] * 4, drop, r, Box()).raise_if_failed()


def test_sphere_in_a_corner_pocket_by_a_wall_reaches_the_floor():
    """Issue 8: floor spheres at (r, y0), (3r, y0), (3r, y0 + 2r), dropped at (2r, y0 + r). It
    rolls down the groove of the diagonal pair and grazes the wall x = 0 exactly where it meets
    the floor (a double root, found only to about 1e-8 rad), which stalled it 4e-10 above the
    floor."""
    r, y0 = 0.01, 0.5
    bed = [[r, y0, r], [3 * r, y0, r], [3 * r, y0 + 2 * r, r]]
    drop = drop_sphere(bed, [r] * 3, r, 2 * r, y0 + r)
    assert drop.status == ON_BOTTOM
    np.testing.assert_allclose(drop.center, [r, y0 + 2 * r, r], atol=1e-12)
    _with_drop(bed, [r] * 3, drop, r, Box()).raise_if_failed()


def test_a_column_of_spheres_as_wide_as_the_box_rests():
    """Issue 8: a sphere as wide as the box lands on top of another; it touches the four walls,
    which it never met as events. It rests (the walls confine it), instead of stalling."""
    box = Box(1.0, 1.0, 3.0)
    bed = [[0.5, 0.5, 0.5]]
    drop = drop_sphere(bed, [0.5], 0.5, 0.5, 0.5, box=box)
    assert drop.status == RESTED
    np.testing.assert_allclose(drop.center, [0.5, 0.5, 1.5])
    _with_drop(bed, [0.5], drop, 0.5, box).raise_if_failed()
    packing = build_packing(
        PackingSpec(sizes=DiscreteSizes((0.5,), (1.0,)), box=box), np.random.default_rng(0)
    )
    assert packing.n_spheres == 3
    assert packing.stop_reason == "bed_full"
    np.testing.assert_allclose(packing.centers[:, 2], [0.5, 1.5, 2.5])
    check(packing).raise_if_failed()


@pytest.mark.parametrize("seed", [2, 5])
def test_few_fines_at_size_ratio_30_build_and_check(seed):
    """Issue 8's failing beds: 0.1 % fines 30 times smaller stalled in four-sphere squares on the
    floor (seed 2 of packbed.pack stopped at sphere 1,392)."""
    spec = PackingSpec(
        sizes=DiscreteSizes((0.05, 0.05 / 30), (0.999, 0.001)), box=Box(0.4, 0.4, 0.4)
    )
    packing = build_packing(spec, np.random.default_rng(seed))
    assert packing.stop_reason == "bed_full"
    check(packing).raise_if_failed()


def test_a_flat_box_fills_a_monolayer_when_overflows_are_dropped():
    """Issue 8: a box one diameter high stopped at the first sphere that would stick out (31 of
    them); with max_overflows the spheres that land on others are dropped until that many come in
    a row, so the floor fills up."""
    box = Box(1.0, 1.0, 0.1)
    sizes = DiscreteSizes((R,), (1.0,))
    first = build_packing(PackingSpec(sizes=sizes, box=box), np.random.default_rng(1))
    filled = build_packing(
        PackingSpec(sizes=sizes, box=box, max_overflows=300), np.random.default_rng(1)
    )
    assert filled.stop_reason == "bed_full"
    assert filled.n_spheres > 2 * first.n_spheres
    assert (filled.status == ON_BOTTOM).all()
    # The first spheres are the same: the rule only changes what happens after an overflow.
    np.testing.assert_array_equal(filled.centers[: first.n_spheres], first.centers)
    check(filled).raise_if_failed()
    # Saturated: a longer run of dropped spheres finds no more room on the floor (0.56 of it
    # covered here; random sequential adsorption of discs, which cannot roll, stops at 0.547).
    longer = build_packing(
        PackingSpec(sizes=sizes, box=box, max_overflows=1000), np.random.default_rng(1)
    )
    assert longer.n_spheres == filled.n_spheres
    coverage = filled.n_spheres * math.pi * R**2 / (box.lx * box.ly)
    assert 0.5 < coverage < 0.7


@pytest.mark.parametrize(("seed", "k"), [(26, 0.0), (58, 0.3), (63, 0.3), (79, 0.3), (85, 0.0)])
def test_a_sphere_wedged_at_the_equator_of_its_support_falls_on(seed, k):
    """Issue 8's campaign, a box two diameters wide: a sphere rolling down a support in a wall
    plane meets the other wall exactly at the support's equator, where the slot is its width (a
    double root, stopped about 1e-8 rad short, with no admissible motion left); it stalled until
    it is lowered to the equator (counters["level_snaps"]) and falls on."""
    spec = PackingSpec(
        sizes=DiscreteSizes((R,), (1.0,)), box=Box(4 * R, 4 * R, 1.0), adhesion=ConstantAdhesion(k)
    )
    packing = build_packing(spec, np.random.default_rng(seed))
    assert packing.stop_reason == "bed_full"
    assert packing.counters["level_snaps"] >= 1
    check(packing).raise_if_failed()


def test_a_fine_grazing_to_the_floor_on_a_coarse_support_stops_on_it():
    """Issue 8, found by an outside try: 0.1 % fines 100 times smaller, seed 2: a fine rolling
    in the groove of a coarse and a fine sphere by the wall y = 0 stopped 1.7e-7 of its own
    radius above the floor (the graze is found to a fraction of the arc's radius, which is the
    coarse sphere's), beyond a snap measured in the fine's radius."""
    spec = PackingSpec(
        sizes=DiscreteSizes((0.05, 0.0005), (0.999, 0.001)), box=Box(0.4, 0.4, 0.4),
        max_spheres=19_960,
    )
    packing = build_packing(spec, np.random.default_rng(2))
    assert packing.n_spheres == 19_960
    assert packing.counters["level_snaps"] >= 1
    check(packing).raise_if_failed()


# Fourteen spheres of sand2.yaml replica 2 (SeedSequence([7, 0, 2]), radii 0.4 and 0.04, K 0.3)
# that fine 92203 meets on its way down: (x, y, z, radius), the last one (92200) a fine on the
# floor right below the equator of fine 87031 (the one before it), from which it fell.
_SAND2_PATH = (
    (3.8525159381103076, 13.67080218998255, 0.11999999999975663, 0.04),
    (3.8991636587307923, 14.07195672840639, 2.0547446614234963, 0.4),
    (3.6426338695537557, 14.227032945297669, 2.7964614768048617, 0.4),
    (3.906052359641904, 13.670414099932225, 0.18888024334744155, 0.04),
    (3.3680755430597435, 13.995791870310125, 3.51140573378677, 0.4),
    (3.953491719604411, 13.681505365493456, 0.2884811993692017, 0.04),
    (3.7668879332733316, 14.456231761316387, 4.0300036360022204, 0.4),
    (3.8055011735358986, 14.504271704614062, 4.827625840761078, 0.4),
    (4.002834239332762, 13.631825489445994, 0.3271751997150713, 0.04),
    (3.8313391095626357, 14.758090516560483, 5.622173138065711, 0.4),
    (3.323931852651183, 13.943852900765604, 5.13425550905118, 0.4),
    (3.868113394155007, 13.57568286836307, 0.11999999999884567, 0.04),
    (3.922684694659728, 13.578912076947312, 0.17840843580346982, 0.04),
    (3.797302611357599, 13.612909900076726, 0.04, 0.04),
)


def test_a_sphere_lowered_to_an_equator_stops_on_the_sphere_below_it():
    """An outside tester's sand filter (sand2.yaml, replicas 2, 4, 15 of 20 failed check()): a
    fine rolls in a groove to 1e-12 above the equator of fine 87031 and is lowered to it (the
    level snap), right above fine 92200 that fell from there before, 3e-13 below it. The drop
    closed that gap without an event search; the fall from the equator then took the sphere
    already entered for one behind it and went through it to the floor. Now the drop is searched
    like a fall: the fine stops on 92200."""
    bed = np.array(_SAND2_PATH)
    drop = drop_sphere(
        bed[:, :3], bed[:, 3], 0.04, 3.7392715675971275, 14.45062949763332,
        box=Box(20.0, 20.0, 10.0), adhesion=ConstantAdhesion(0.3),
    )
    gaps = np.linalg.norm(bed[:, :3] - drop.center, axis=1) - bed[:, 3] - 0.04
    assert gaps.min() >= -1e-9 * 0.04
    assert drop.status == STUCK
    assert set(drop.supports) == {len(bed) - 1, len(bed) - 3}
    assert drop.center[2] == pytest.approx(0.12, abs=1e-9)


# A fine of radius 0.0025 on the floor and one of 0.005 on the floor touching it: a third fine of
# 0.0025 on the apex of the first also touches the second, exactly (true whenever the second is
# twice as large). Staged feeds (sand, then 0.005 and 0.0025) send fines down the same grooves,
# released at the same point, onto such apexes. The sphere at the apex is left in the direction
# of the sum of the unloaded contacts' normals (the wall's and the second fine's), which ran into
# the second fine: met at s = 0, it was back at the apex with the same contacts and the same
# direction, without end (seeds 1 and 2 of the reported command, spheres 266 and 522).
_FINE = 0.0025
_APEX_WALL_BED = (  # seed 1, spheres 162 and 235, by the wall x = 0
    (0.0025000000000000022, 0.47236067977499785, 0.0025, 0.0025),
    (0.009187734767689207, 0.47465724322438063, 0.005, 0.005),
)


def _apex_mid_bed():
    """A 0.0025 fine on the floor mid-box between two 0.005 fines touching it, exactly opposite:
    their normals at its apex cancel, so the way off is random, and each random way ran into
    one of them (s = 0), forever."""
    d = math.sqrt((0.005 + _FINE) ** 2 - _FINE**2)
    return ((0.25, 0.25, _FINE, _FINE), (0.25 + d, 0.25, 0.005, 0.005),
            (0.25 - d, 0.25, 0.005, 0.005))


def _apex_drops():
    """(status, centre) of fines dropped onto the apexes of the two beds, for a few seeds."""
    out = []
    for bed in (np.array(_APEX_WALL_BED), np.array(_apex_mid_bed())):
        for seed in range(3):
            drop = drop_sphere(bed[:, :3], bed[:, 3], _FINE, bed[0, 0], bed[0, 1],
                               box=Box(0.5, 0.5, 0.5), rng=np.random.default_rng(seed))
            out.append([int(drop.status), *drop.center.tolist(), *drop.supports])
    return out


@pytest.mark.parametrize("bed", ["wall", "mid"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_fine_on_the_apex_of_a_fine_leaves_every_unloaded_contact(bed, seed):
    """A fine dropped exactly onto the apex of a fine on the floor that a twice larger fine (and
    the wall) also touches rolls off the apex away from all of them, down to the floor."""
    spheres = np.array(_APEX_WALL_BED if bed == "wall" else _apex_mid_bed())
    drop = drop_sphere(spheres[:, :3], spheres[:, 3], _FINE, spheres[0, 0], spheres[0, 1],
                       box=Box(0.5, 0.5, 0.5), rng=np.random.default_rng(seed))
    assert drop.status == ON_BOTTOM
    assert drop.center[2] == pytest.approx(_FINE)
    assert drop.supports[0] == 0  # it rolled off the fine below it
    _with_drop(spheres[:, :3].tolist(), spheres[:, 3].tolist(), drop, _FINE,
               Box(0.5, 0.5, 0.5)).raise_if_failed()


def test_apex_drops_agree_jitted_and_interpreted():
    """The apex drops with NUMBA_DISABLE_JIT=1 in a subprocess end where the compiled ones do."""
    assert interpreted("test_degenerate", "_apex_drops") == _apex_drops()


def _rest_pocket(wall):
    """(centres, radii, supports, p): a 0.0025 fine touching exactly two 0.005 fines on the
    floor and a third support (a 0.005 fine, or the wall x = 0 when wall)."""
    big = 0.005
    if wall:
        centers = np.array([[big, 0.25, big], [big, 0.25 + 2 * big, big]])
        supports = (0, 1, BOX_WALLS[0].contact_id)
    else:
        centers = np.array([[0.25, 0.25, big], [0.25 + 2 * big, 0.25, big],
                            [0.25 + big, 0.25 + math.sqrt(3) * big, big]])
        supports = (0, 1, 2)
    radii = np.full(len(centers), big)
    # The point at distance big + _FINE from every support: on the x = _FINE plane by the wall,
    # else above the triangle's centroid.
    if wall:
        px = _FINE
        py = 0.25 + big
    else:
        px = 0.25 + big
        py = 0.25 + big / math.sqrt(3)
    horizontal = math.hypot(px - centers[0, 0], py - centers[0, 1])
    p = np.array([px, py, big + math.sqrt((big + _FINE) ** 2 - horizontal**2)])
    return centers, radii, supports, p


def _support_gaps(centers, radii, supports, p, wall_normals, wall_offsets):
    """(gaps, unit normals from support to p) of the fine at p to each support."""
    gaps, normals = [], []
    for cid in supports:
        if cid >= 0:
            gaps.append(np.linalg.norm(p - centers[cid]) - radii[cid] - _FINE)
            normals.append((p - centers[cid]) / np.linalg.norm(p - centers[cid]))
        else:
            w = wall_index(cid)
            gaps.append(float(wall_normals[w] @ p - wall_offsets[w] - _FINE))
            normals.append(wall_normals[w])
    return np.array(gaps), np.array(normals)


def _closed_rests():
    """close_gaps (a rest's bound) on the two pockets with the third support's gap opened by 0,
    1e-13 r, 1.5e-9 r (a rejoined support, over check()'s 1e-9 r) and 1e-6 r: (gap, closed, p)
    each."""
    out = []
    for wall in (False, True):
        centers, radii, supports, exact = _rest_pocket(wall)
        _, wall_normals, wall_offsets = Box(0.5, 0.5, 0.5).kernel_arrays()
        n = [(exact - centers[c]) / np.linalg.norm(exact - centers[c]) for c in supports[:2]]
        along = np.cross(n[0], n[1])  # keeps the first two gaps, to first order
        probe = 1e-6 * _FINE
        rate = _support_gaps(centers, radii, supports, exact + probe * along, wall_normals,
                             wall_offsets)[0][2] / probe
        for opened in (0.0, 1e-13, 1.5e-9, 1e-6):
            p = exact + along * opened * _FINE / rate
            before, normals = _support_gaps(centers, radii, supports, p, wall_normals,
                                            wall_offsets)
            x, y, z, closed = close_gaps(*p, _FINE, *normals.ravel(), *before, REST_SHIFT_MAX)
            out.append([opened, float(before[2] / _FINE), bool(closed), [x, y, z], p.tolist()])
    return out


def test_a_rest_on_a_support_rejoined_short_of_it_is_moved_onto_all_three():
    """A rest whose third support is 1.5e-9 r away (rejoined where it was left, as in a staged
    feed's bed that failed check()) is moved to touch all three within rounding; one at a
    rounding-level gap is left to the bit, and one 1e-6 r away (no rejoin makes it) as found."""
    _, wall_normals, wall_offsets = Box(0.5, 0.5, 0.5).kernel_arrays()
    for k, (opened, gap, closed, moved, p) in enumerate(_closed_rests()):
        centers, radii, supports, _ = _rest_pocket(wall=k >= 4)
        assert gap == pytest.approx(opened, rel=1e-4, abs=1e-14)
        assert closed == (opened == 1.5e-9)
        after, _ = _support_gaps(centers, radii, supports, np.array(moved), wall_normals,
                                 wall_offsets)
        if closed:
            assert np.abs(after).max() <= 1e-13 * _FINE
            assert np.linalg.norm(np.array(moved) - p) <= 1e-8 * _FINE
        else:
            assert moved == p


def test_closed_rests_agree_jitted_and_interpreted():
    """close_gaps with NUMBA_DISABLE_JIT=1 moves the rests as the compiled one does."""
    assert interpreted("test_degenerate", "_closed_rests") == _closed_rests()
