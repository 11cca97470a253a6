"""The first inertial settle step (kernels/inertial.py): single spheres dropped onto small
hand-built beds end non-overlapping, inside the box, and at rest."""

import math

import numpy as np
import pytest
from engine_helpers import interpreted, make_packing
from inertial_helpers import drop_inertial, settle_from

from packbed.kernels import deposition as dep
from packbed.kernels import flight, geometry, inertial
from packbed.kernels.container import box_walls, wall_index

R = 0.05
TRIANGLE = np.array([
    [0.5 - R, 0.5 - R / math.sqrt(3.0), R],
    [0.5 + R, 0.5 - R / math.sqrt(3.0), R],
    [0.5, 0.5 + 2.0 * R / math.sqrt(3.0), R],
])  # three touching spheres on the floor, centroid (0.5, 0.5)
POCKET_Z = R + math.sqrt((2 * R) ** 2 - (2 * R / math.sqrt(3.0)) ** 2)


def _check_final(centers, radii, r, status, final, supports, box=(1.0, 1.0, 1.0)):
    """Non-overlapping, inside, and at rest for its status (the test's own geometry)."""
    assert status in (dep.ON_BOTTOM, dep.STUCK, dep.RESTED)
    tol = 1e-9 * r
    if len(radii):
        gaps = np.linalg.norm(centers - final, axis=1) - radii - r
        assert gaps.min() >= -tol
    for axis in (0, 1):
        assert final[axis] - r >= -tol
        assert box[axis] - final[axis] - r >= -tol
    assert final[2] - r >= -tol
    if status == dep.ON_BOTTOM:
        assert final[2] == pytest.approx(r, abs=tol)
    elif status == dep.RESTED:
        wall_normals, wall_offsets = box_walls(box[0], box[1])
        n = np.zeros((geometry.MAX_CONTACTS, 3))
        for a, s in enumerate(supports):
            if s >= 0:
                d = final - centers[s]
                assert np.linalg.norm(d) - radii[s] - r == pytest.approx(0.0, abs=tol)
                n[a] = d / np.linalg.norm(d)
            else:
                w = wall_index(s)
                n[a] = wall_normals[w]
                assert n[a] @ final - wall_offsets[w] - r == pytest.approx(0.0, abs=tol)
        assert geometry.solve_supports(n, 3, 0)[0] == geometry.REST


def test_falls_to_the_floor_of_an_empty_box():
    status, final, _, counts, _ = drop_inertial(np.zeros((0, 3)), np.zeros(0), R, 0.3, 0.6,
                                                release_height=0.4)
    assert status == dep.ON_BOTTOM
    assert final == pytest.approx([0.3, 0.6, R], abs=1e-15)
    assert counts[inertial.COUNT_IMPACTS] == 0


def test_head_on_landing_rolls_off_and_lifts_off():
    """Exactly on top of a sphere the impact stops it dead on an unstable equilibrium: it
    leaves in a random direction, lifts off (no longer a great circle to the equator) and falls
    to the floor."""
    status, final, _, counts, shared = drop_inertial(TRIANGLE[:1], [R], R, *TRIANGLE[0, :2])
    assert status == dep.ON_BOTTOM
    assert shared[dep.COUNT_RANDOM_TIES] == 1
    assert counts[inertial.COUNT_LIFT_OFFS] == 1
    _check_final(TRIANGLE[:1], np.array([R]), R, status, final, [-1, -1, -1])


def test_straight_into_a_pocket_of_three_rests_at_once():
    status, final, supports, counts, _ = drop_inertial(TRIANGLE, [R, R, R], R, 0.5, 0.5,
                                                       release_height=0.3)
    assert status == dep.RESTED
    assert sorted(supports) == [0, 1, 2]
    assert final == pytest.approx([0.5, 0.5, POCKET_Z], abs=1e-9)
    assert counts[inertial.COUNT_REST_RULE] == 0  # stopped dead by the impact itself
    _check_final(TRIANGLE, np.full(3, R), R, status, final, supports)


@pytest.mark.parametrize("offset", [0.004, 0.012, 0.02])
def test_off_centre_from_rest_settles_in_the_pocket(offset):
    """Released at rest just above the bed, off the pocket's centre: plastic impacts, slides in
    the grooves (with turning points) and the collapse rule take it into the pocket, where the
    last impact stops it on all three."""
    status, final, supports, counts, _ = drop_inertial(
        TRIANGLE, [R, R, R], R, 0.5 + offset, 0.5 + 0.3 * offset
    )
    assert status == dep.RESTED
    assert final == pytest.approx([0.5, 0.5, POCKET_Z], abs=1e-9)
    assert counts[inertial.COUNT_IMPACTS] > 1
    assert counts[inertial.COUNT_COLLAPSE] > 0
    _check_final(TRIANGLE, np.full(3, R), R, status, final, supports)


@pytest.mark.parametrize("height", [0.05, 0.3])
@pytest.mark.parametrize("offset", [0.004, 0.012, 0.02])
def test_off_centre_from_higher_ends_valid(height, offset):
    """From one to six diameters it may keep enough speed to ride over a support and leave the
    pocket: wherever it ends, it is inside, not overlapping and at rest."""
    status, final, supports, _, _ = drop_inertial(
        TRIANGLE, [R, R, R], R, 0.5 + offset, 0.5 + 0.3 * offset, release_height=height
    )
    _check_final(TRIANGLE, np.full(3, R), R, status, final, supports)


@pytest.mark.parametrize(("k", "height"), [(0.0, 0.0), (0.0, 0.1), (0.3, 0.0), (0.3, 0.1)])
def test_random_drops_onto_a_small_bed(k, height):
    """Spheres dropped at random onto a quasi-static bed of 40 spheres (each onto the
    same bed): every one ends inside, not overlapping, on the floor, stuck or at rest."""
    bed = make_packing((0.03,), (1.0,), k=0.0, box=(0.3, 0.3, 0.15), seed=2)
    centers, radii = bed.centers, bed.radii
    assert 30 < len(radii) < 60
    rng = np.random.default_rng(7)
    statuses = []
    for _ in range(12):
        x, y = rng.uniform(0.03, 0.27, size=2)
        status, final, supports, _, _ = drop_inertial(
            centers, radii, 0.03, x, y, box=(0.3, 0.3, 1.0), k=k, release_height=height,
            seed=int(rng.integers(1000)))
        _check_final(centers, radii, 0.03, status, final, supports, box=(0.3, 0.3, 1.0))
        statuses.append(status)
    assert dep.RESTED in statuses or dep.STUCK in statuses


G = 9.81
SUPPORT = np.array([[0.5, 0.5, R]])  # one sphere on the floor


def _leaving_support(theta, w):
    """A sphere touching SUPPORT at polar angle theta, moving downhill along its surface at the
    speed that gives the contact the normal acceleration w g (w = |v|^2 / rho - n_z: 0 where it
    lifts off, where the push N = 0): (position, velocity)."""
    rho = 2.0 * R
    n = np.array([math.sin(theta), 0.0, math.cos(theta)])
    downhill = np.array([math.cos(theta), 0.0, -math.sin(theta)])
    return SUPPORT[0] + rho * n, math.sqrt(rho * G * (n[2] + w)) * downhill


@pytest.mark.parametrize("theta", [0.3, 0.6, 0.9])
def test_leaving_a_support_within_the_support_tolerance_flies_off(theta):
    """A sphere leaving a support with a normal acceleration inside the support problem's
    tolerance of zero (-3e-11 g) but beyond the flight's own (about 4e-12 g): the support
    problem lets it fly, and the flight must not close on that support at t = 0. It did, event
    after event, until the event budget ran out (Fig. 4 K = 0 replica 0, sphere 16,729: FAILED
    after 10,000 zero-time flights); now it flies to the floor."""
    w = -3e-11
    p, v = _leaving_support(theta, w)
    rho = 2.0 * R
    # The premise: the support problem lets it go, the flight's own test closes it at t = 0.
    n = np.zeros((geometry.MAX_CONTACTS, 3))
    n[0] = (p - SUPPORT[0]) / rho
    m = inertial.carrying_supports(n, 1, np.array([v @ v / rho]), np.zeros(1), G, 0, 0)[0]
    assert m == 0
    assert flight.sphere_touch_time(*p, *v, G, *SUPPORT[0], rho, 1.0, False) == 0.0
    status, final, supports, _, shared = settle_from(SUPPORT, [R], R, p, v, max_events=100)
    assert status == dep.ON_BOTTOM
    assert shared[dep.COUNT_EVENTS] <= 3
    _check_final(SUPPORT, np.array([R]), R, status, final, supports)


def test_integrated_slide_among_more_fines_than_the_obstacle_capacity():
    """A coarse sphere sliding sideways on a coarse support (a spherical pendulum, integrated)
    with more fines within reach of the whole sphere |x - c| = rho than the obstacle arrays
    hold (a lattice of fines around the support, clear of both coarse spheres). It failed at
    once (the obstacles of that whole sphere were gathered: Fig. 4 K = 0 replica 0, sphere
    61,640); the obstacles are now those within reach of the path up to a horizon, and it ends
    valid."""
    fine = 0.005
    rho = 2.0 * R
    reach = rho + R + fine  # of the support's centre: every sphere the slide could touch
    theta = 0.3
    p = SUPPORT[0] + rho * np.array([math.sin(theta), 0.0, math.cos(theta)])
    ticks = np.arange(-reach, reach, 2.2 * fine)
    lattice = np.stack(np.meshgrid(ticks, ticks, ticks, indexing="ij"), -1).reshape(-1, 3)
    fines = SUPPORT[0] + lattice
    keep = ((np.linalg.norm(lattice, axis=1) <= reach) & (fines[:, 2] >= fine)
            & (np.linalg.norm(lattice, axis=1) > R + 1.1 * fine)
            & (np.linalg.norm(fines - p, axis=1) > R + 1.1 * fine))
    fines = fines[keep]
    assert len(fines) > inertial.OBSTACLE_CAPACITY
    centers = np.vstack([SUPPORT, fines])
    radii = np.concatenate([[R], np.full(len(fines), fine)])
    status, final, supports, counts, _ = settle_from(centers, radii, R, p, (0.0, 0.3, 0.0))
    assert status != dep.FAILED
    _check_final(centers, radii, R, status, final, supports)
    assert counts[inertial.COUNT_PENDULUM] >= 1


# A fine sphere near rest in a pocket of a coarse sphere and two fines, and the fines around it
# (Fig. 4 K = 0.3 replica 0, sphere 42,034, copied from the bed at its 389th event): centre,
# radius of each; the moving sphere's centre and velocity (a speed of 7e-9, left by a slide of
# 1.5e-8 s), K = 0.3, g = 1.
NEAR_REST_SPHERES = np.array([
    [0.457220951401755, 0.6684107325635913, 0.06875110064319145, 0.05],
    [0.42752418004061615, 0.7178204683301634, 0.0750276673410092, 0.005],
    [0.4375892170846274, 0.7189056772393874, 0.08384624858256862, 0.005],
    [0.42023456207048515, 0.7073516130883645, 0.08060921298020024, 0.005],
    [0.4364451171199346, 0.7206521109397488, 0.09362587048737821, 0.005],
    [0.4377294405950074, 0.7195856676733702, 0.07387038018042869, 0.005],
    [0.4167076682540362, 0.7130612804758105, 0.07319566333564881, 0.005],
    [0.43593108117690255, 0.7277865408308462, 0.0793028366099368, 0.005],
    [0.4243805990734056, 0.7131443542513809, 0.06676619920122902, 0.005],
    [0.44536418569020764, 0.7177251312493433, 0.09002331700924424, 0.005],
    [0.4314222938070246, 0.7202166446948917, 0.06613592690995442, 0.005],
    [0.42230821440544164, 0.7234798567349713, 0.06864291790377945, 0.005],
])
NEAR_REST_START = ([0.4292837938811024, 0.7133363955640051, 0.08379104856974538],
                   [2.3062464054356975e-09, -5.886222895430068e-09, -3.4749549381299903e-09])


def _near_rest():
    """settle_from for the sphere near rest in NEAR_REST_SPHERES' pocket."""
    return settle_from(NEAR_REST_SPHERES[:, :3], NEAR_REST_SPHERES[:, 3], 0.005,
                       *NEAR_REST_START, k=0.3, g=1.0, max_events=1000)


def test_near_rest_in_a_pocket_is_rest_not_a_loop_of_tiny_slides():
    """A speed of 1e-11 after the impact left one contact at a rate just past the separation
    tolerance while the acceleration closed it at second order: the support problem let it go,
    a slide of 1.5e-8 s ran back into it, and so on until the event budget ran out (FAILED after
    1000 events here). A speed below REST_SPEED sqrt(g r) is rest: the sphere slides from rest
    in the groove the support problem gives and ends in a few events."""
    status, final, supports, _, shared = _near_rest()
    assert status != dep.FAILED
    assert shared[dep.COUNT_EVENTS] <= 20
    _check_final(NEAR_REST_SPHERES[:, :3], NEAR_REST_SPHERES[:, 3], 0.005, status, final,
                 supports)


def test_jitted_and_interpreted_settle_agree():
    """The same drops with NUMBA_DISABLE_JIT=1 in a subprocess give the same final centres."""
    assert interpreted("test_inertial_settle", "_parity_drops") == _parity_drops()


def _parity_drops():
    """Final status and centre of a few pocket drops (compared jitted against interpreted)."""
    out = []
    for offset, height in ((0.004, 0.0), (0.02, 0.05), (0.012, 0.3)):
        status, final, _, _, _ = drop_inertial(TRIANGLE, [R, R, R], R, 0.5 + offset,
                                               0.5 + 0.3 * offset, release_height=height)
        out.append([status, *final.tolist()])
    # Leaving a support with a normal acceleration within the support tolerance of zero.
    status, final, _, _, _ = settle_from(SUPPORT, [R], R, *_leaving_support(0.6, -3e-11),
                                         max_events=100)
    out.append([status, *final.tolist()])
    # Near rest in a pocket (a speed of 7e-9).
    status, final, _, _, _ = _near_rest()
    out.append([status, *final.tolist()])
    return out
