"""Constrained motion with inertia (kernels/sliding.py), jitted and interpreted: lift-off angles
from mechanics, the normal forces against a direct force balance, energy and angular momentum,
contact events along the path."""

import math

import numpy as np
import pytest

from packbed.kernels import sliding

MODES = ["jit", "python"]
G = 9.81
RHO = 0.1  # contact distance r + R of the moving sphere and its support
NO_SPHERES = np.zeros((1, 3))
NO_RR = np.ones(1)
NO_PLANES = np.zeros((1, 3))
NO_OFFSETS = np.zeros(1)


def _kernel(fn, mode):
    return fn if mode == "jit" else getattr(fn, "py_func", fn)  # plain under NUMBA_DISABLE_JIT


def _slide(mode, p, v, c=(0.0, 0.0, 1.0), k=0.0, tau=0.0, r=0.05, t_max=50.0, spheres=None,
           rr=None, planes=None, offsets=None, tol=sliding.SLIDE_TOL, touching_spheres=()):
    """slide_on_sphere on a support at c (default high above the floor), with obstacles (those
    of touching_spheres, by index, flagged as touching at the start)."""
    n_s = 0 if spheres is None else len(spheres)
    n_p = 0 if planes is None else len(planes)
    spheres = NO_SPHERES if spheres is None else np.asarray(spheres, dtype=float)
    rr = NO_RR if rr is None else np.asarray(rr, dtype=float)
    planes = NO_PLANES if planes is None else np.asarray(planes, dtype=float)
    offsets = NO_OFFSETS if offsets is None else np.asarray(offsets, dtype=float)
    touching = np.zeros(n_s + n_p + 1, dtype=np.bool_)
    touching[list(touching_spheres)] = True
    out = _kernel(sliding.slide_on_sphere, mode)(
        *p, *v, *c, RHO, G, k, tau, r, t_max, spheres, rr, n_s, planes, offsets, n_p, touching,
        tol
    )
    return out[0], np.array(out[1:4]), np.array(out[4:7]), out[7], out[8]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("k", [0.0, 0.3, 0.6])
def test_lift_off_from_the_top_closed_form(mode, k):
    """From rest at the top of a support, N / m = g (3 cos s - 2 + K): lift-off at
    cos(theta) = (2 - K) / 3, 2/3 without adhesion; the speed there is sqrt(g rho (c + K))."""
    react = _kernel(sliding.single_reaction_coefficients, mode)
    speed = _kernel(sliding.speed2_coefficients, mode)
    first = _kernel(sliding.circle_first_event, mode)
    d, a, b = react(0.0, G, k, RHO, 1.0, 0.0)
    assert (d, a, b) == pytest.approx((G * (k - 2.0), 3.0 * G, 0.0), rel=1e-15)
    s, kind, who = first(0.0, G, RHO, math.pi, *speed(0.0, G, RHO, 1.0, 0.0), 1, d, a, b,
                         0.0, 0.0, 0.0)
    assert kind == sliding.EVENT_LIFT_OFF
    assert who == 0
    assert math.cos(s) == pytest.approx((2.0 - k) / 3.0, abs=1e-12)
    state = _kernel(sliding.circle_state, mode)(0, 0, 0, RHO, 0, 0, 1, 1, 0, 0, 0.0, G, s)
    assert np.linalg.norm(state[3:]) ** 2 == pytest.approx(G * RHO * (math.cos(s) + k), rel=1e-12)
    # The velocity there is tangent to the support.
    assert np.dot(state[:3], state[3:]) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("mode", MODES)
def test_turning_point_on_a_circle(mode):
    """Started uphill below the top with too little speed to pass it: the speed falls to zero
    where v0^2 = 2 g (z_turn - z0), before any lift-off."""
    speed = _kernel(sliding.speed2_coefficients, mode)
    react = _kernel(sliding.single_reaction_coefficients, mode)
    first = _kernel(sliding.circle_first_event, mode)
    theta0 = 0.6  # start on the +x side, moving up over the top towards -x
    u = (math.sin(theta0), 0.0, math.cos(theta0))
    w = (math.cos(theta0), 0.0, -math.sin(theta0))
    w = tuple(-q for q in w)
    v0sq = 0.2 * 2 * G * RHO * (1 - math.cos(theta0))  # a fifth of the climb to the top
    s, kind, _ = first(v0sq, G, RHO, math.pi, *speed(v0sq, G, RHO, u[2], w[2]), 1,
                       *react(v0sq, G, 0.0, RHO, u[2], w[2]), 0.0, 0.0, 0.0)
    assert kind == sliding.EVENT_TURN
    z = RHO * (math.cos(s) * u[2] + math.sin(s) * w[2])
    assert 2 * G * (z - RHO * u[2]) == pytest.approx(v0sq, rel=1e-10)


def _force_balance(n0, n1, e_rho, tangent, v2, rho):
    """Net normal forces (f0, f1) per unit mass from -g e_z + f0 n0 + f1 n1 + a_t t = -v^2 / rho
    e_rho (a direct 3 x 3 solve, independent of the kernel's algebra)."""
    m = np.column_stack((n0, n1, tangent))
    rhs = -v2 / rho * e_rho + np.array([0.0, 0.0, G])
    return np.linalg.solve(m, rhs)[:2]


@pytest.mark.parametrize("mode", MODES)
def test_groove_reactions_match_a_direct_force_balance(mode):
    """Random grooves of two spheres (and a sphere and a wall) and points along the circle: the
    kernel's sinusoids for N_k equal the force balance solved directly, plus K_k g."""
    terms = _kernel(sliding.groove_normal_terms, mode)
    coeffs = _kernel(sliding.groove_reaction_coefficients, mode)
    rng = np.random.default_rng(3)
    for case in range(30):
        c0 = np.zeros(3)
        c1 = rng.normal(size=3) * 0.08
        d0, d1 = 0.08, 0.07 + 0.02 * rng.uniform()
        axis = (c1 - c0) / np.linalg.norm(c1 - c0)
        dist = np.linalg.norm(c1 - c0)
        if not abs(d0 - d1) < dist < d0 + d1:
            continue
        # The groove circle: centre on the axis, radius from the two contact distances.
        t0 = (dist**2 + d0**2 - d1**2) / (2 * dist)
        q = c0 + t0 * axis
        rho = math.sqrt(d0**2 - t0**2)
        if case % 3 == 0:
            # A sphere and a wall: the axis is the wall normal, the wall's alpha 0 and beta 1.
            axis = np.array([1.0, 0.0, 0.0])
            q = c0 + np.array([0.03, 0.0, 0.0])
            rho = math.sqrt(d0**2 - 0.03**2)
        u = np.cross(axis, rng.normal(size=3))
        u /= np.linalg.norm(u)
        w = np.cross(axis, u)
        alpha0, beta0 = terms(*q, *axis, rho, *c0, d0)
        if case % 3 == 0:
            alpha1, beta1 = 0.0, 1.0
        else:
            alpha1, beta1 = terms(*q, *axis, rho, *c1, d1)
        k0, k1 = 0.2, 0.1
        v0sq = rng.uniform(0.0, 2.0) * G * rho
        out = coeffs(v0sq, G, rho, u[2], w[2], axis[2], alpha0, beta0, k0, alpha1, beta1, k1)
        for s in rng.uniform(0, 2 * math.pi, size=5):
            e_rho = math.cos(s) * u + math.sin(s) * w
            tangent = -math.sin(s) * u + math.cos(s) * w
            p = q + rho * e_rho
            n0 = (p - c0) / np.linalg.norm(p - c0)
            n1 = axis if case % 3 == 0 else (p - c1) / np.linalg.norm(p - c1)
            assert n0 == pytest.approx(alpha0 * e_rho + beta0 * axis, abs=1e-12)
            v2 = v0sq + 2 * G * (q[2] + rho * u[2] - p[2])
            f0, f1 = _force_balance(n0, n1, e_rho, tangent, v2, rho)
            got0 = out[0] + out[1] * math.cos(s) + out[2] * math.sin(s)
            got1 = out[3] + out[4] * math.cos(s) + out[5] * math.sin(s)
            assert got0 == pytest.approx(f0 + k0 * G, abs=1e-9)
            assert got1 == pytest.approx(f1 + k1 * G, abs=1e-9)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("k", [0.0, 0.3])
def test_integrator_lift_off_released_at_rest_near_the_top(mode, k):
    """Released at rest 1e-4 rad from the top (a nudge): the integrated path lifts off where the
    energy and the push give cos(theta) = (2 cos(theta0) - K) / 3, to the integrator's
    tolerance, with the energy conserved and the path on the support."""
    theta0 = 1e-4
    c = np.array([0.0, 0.0, 1.0])
    p = c + RHO * np.array([math.sin(theta0), 0.0, math.cos(theta0)])
    t, x, v, kind, _ = _slide(mode, p, np.zeros(3), c=c, k=k)
    assert kind == sliding.EVENT_LIFT_OFF
    cos_lift = (x[2] - c[2]) / RHO
    assert cos_lift == pytest.approx((2.0 * math.cos(theta0) - k) / 3.0, abs=1e-8)
    assert np.linalg.norm(x - c) == pytest.approx(RHO, rel=1e-14)
    assert 0.5 * v @ v + G * x[2] == pytest.approx(G * p[2], rel=1e-13)
    assert abs(x[1]) < 1e-15  # stays in the vertical plane of the nudge
    # The push is (just) not negative at the returned state.
    assert G * (cos_lift + k) - v @ v / RHO >= -1e-12 * G
    # Time: the planar pendulum from theta0 needs about sqrt(rho / g) ln(1 / theta0) to leave.
    assert 5.0 * math.sqrt(RHO / G) < t < 20.0 * math.sqrt(RHO / G)


@pytest.mark.parametrize("mode", MODES)
def test_spherical_pendulum_energy_and_angular_momentum(mode):
    """With a sideways velocity the path leaves the vertical plane. Energy is kept exactly by
    the projection; the vertical angular momentum (x - c) x v . e_z, which the integrator does
    not enforce, is conserved to its tolerance; and the lift-off height is the one energy and
    the push give, z - c_z = rho (2 E / (g rho) - K) / 3, whatever the sideways motion."""
    c = np.array([0.0, 0.0, 1.0])
    theta0, k = 0.3, 0.2
    n = np.array([math.sin(theta0), 0.0, math.cos(theta0)])
    v = np.array([0.0, 0.4, 0.0]) * math.sqrt(G * RHO)  # sideways, tangent to the support
    lz0 = np.cross(RHO * n, v)[2]
    t, x, v1, kind, _ = _slide(mode, c + RHO * n, v, c=c, k=k)
    assert kind == sliding.EVENT_LIFT_OFF
    assert abs(x[1]) > 1e-3  # it went round
    energy = 0.5 * v @ v + G * RHO * n[2]
    assert 0.5 * v1 @ v1 + G * (x[2] - c[2]) == pytest.approx(energy, rel=1e-13)
    assert np.cross(x - c, v1)[2] == pytest.approx(lz0, rel=1e-8)
    assert (x[2] - c[2]) / RHO == pytest.approx((2 * energy / (G * RHO) - k) / 3, abs=1e-8)
    assert t > 0.0


@pytest.mark.parametrize("mode", MODES)
def test_integrator_matches_the_circle_closed_form_with_a_contact(mode):
    """A planar path from rest meets an obstacle sphere: the integrator stops where the closed
    form (circle_contact on the great circle) does, outside the obstacle by at most 1e-9 of the
    smaller radius, with the same speed."""
    c = np.array([0.0, 0.0, 1.0])
    theta0 = 0.2
    u = np.array([math.sin(theta0), 0.0, math.cos(theta0)])
    w = np.array([math.cos(theta0), 0.0, -math.sin(theta0)])
    r = 0.05
    # Met at about 0.48 rad from the top, before the lift-off (0.87 rad).
    obstacle = c + 0.15 * np.array([math.sin(1.2), 0.0, math.cos(1.2)]) + np.array([0, 0.01, 0])
    rr = 0.1
    s, kind, who = _kernel(sliding.circle_contact, mode)(
        *c, RHO, *u, *w, r, math.pi, obstacle[None, :], np.array([rr]), 1, NO_PLANES,
        NO_OFFSETS, 0
    )
    assert kind == sliding.EVENT_SPHERE
    assert who == 0
    exact = _kernel(sliding.circle_state, mode)(*c, RHO, *u, *w, 0.0, G, s)
    _, x, v, kind, who = _slide(mode, c + RHO * u, np.zeros(3), c=c, spheres=[obstacle], rr=[rr])
    assert kind == sliding.EVENT_SPHERE
    assert who == 0
    gap = np.linalg.norm(x - obstacle) - rr
    assert 0.0 <= gap <= 1e-9 * r
    assert x == pytest.approx(np.array(exact[:3]), abs=1e-9)
    assert v == pytest.approx(np.array(exact[3:]), abs=1e-7)


@pytest.mark.parametrize("mode", MODES)
def test_circle_contacts_match_dense_sampling(mode):
    """circle_contact against random obstacles, a wall and the floor, by dense sampling."""
    contact = _kernel(sliding.circle_contact, mode)
    rng = np.random.default_rng(6)
    r = 0.05
    checked = 0
    for _ in range(60):
        q = np.array([0.5, 0.5, rng.uniform(0.06, 0.3)])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        w = np.cross(u, rng.normal(size=3))
        w /= np.linalg.norm(w)
        centers = q + rng.normal(size=(3, 3)) * 0.1
        rr = rng.uniform(0.05, 0.1, size=3)
        s_grid = np.linspace(0.0, math.pi, 20_001)
        path = q + RHO * (np.cos(s_grid)[:, None] * u + np.sin(s_grid)[:, None] * w)
        gaps = np.min(np.linalg.norm(path[:, None, :] - centers[None], axis=2) - rr, axis=1)
        gaps = np.minimum(gaps, path[:, 2] - r)
        gaps = np.minimum(gaps, path[:, 0] - r)  # the wall x = 0
        if gaps[0] <= 0.0:
            continue
        s, kind, _ = contact(*q, RHO, *u, *w, r, math.pi, centers, rr, 3,
                             np.array([[1.0, 0.0, 0.0]]), np.zeros(1), 1)
        below = np.flatnonzero(gaps <= 0.0)
        if below.size:
            assert s == pytest.approx(s_grid[below[0]], abs=2e-4)
            checked += 1
        else:
            assert kind == sliding.EVENT_NONE
    assert checked > 10


@pytest.mark.parametrize("mode", MODES)
def test_drag_on_the_support(mode):
    """With drag the sphere is slower at each height, so the push stays positive longer: it
    lifts off lower; with a very long relaxation time it is the drag-free path."""
    c = np.array([0.0, 0.0, 1.0])
    p = c + RHO * np.array([math.sin(0.05), 0.0, math.cos(0.05)])
    _, x_free, _, kind, _ = _slide(mode, p, np.zeros(3), c=c)
    assert kind == sliding.EVENT_LIFT_OFF
    _, x_slow, _, kind, _ = _slide(mode, p, np.zeros(3), c=c, tau=1e6)
    assert x_slow == pytest.approx(x_free, abs=1e-7)
    t_scale = math.sqrt(RHO / G)
    _, x_drag, v_drag, kind, _ = _slide(mode, p, np.zeros(3), c=c, tau=0.5 * t_scale)
    assert kind == sliding.EVENT_LIFT_OFF
    assert x_drag[2] < x_free[2] - 0.01 * RHO
    assert G * (x_drag[2] - c[2]) / RHO - v_drag @ v_drag / RHO == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("mode", MODES)
def test_floor_and_wall_events_on_the_support(mode):
    """A sphere of radius 0.08 on a support of radius 0.02 (contact distance rho = 0.1) from
    0.5 rad: lift-off at cos(theta) = 2 cos(0.5) / 3 = 0.585. Support centre 0.05 above the
    floor: it lifts off first; 0.02 (the support on the floor): the floor, at cos(theta) = 0.6,
    comes first; a wall crossed at 0.7 rad comes before both. Never inside any of them."""
    r = 0.08
    p_rel = RHO * np.array([math.sin(0.5), 0.0, math.cos(0.5)])
    c = np.array([0.5, 0.5, 0.05])
    _, x, _, kind, _ = _slide(mode, c + p_rel, np.zeros(3), c=c, r=r)
    assert kind == sliding.EVENT_LIFT_OFF
    c = np.array([0.5, 0.5, 0.02])
    _, x, _, kind, _ = _slide(mode, c + p_rel, np.zeros(3), c=c, r=r)
    assert kind == sliding.EVENT_FLOOR
    assert 0.0 <= x[2] - r <= 1e-9 * r
    offset = 0.5 + RHO * math.sin(0.7) + r
    _, x, _, kind, who = _slide(mode, c + p_rel, np.zeros(3), c=c, r=r,
                                planes=np.array([[-1.0, 0.0, 0.0]]), offsets=np.array([-offset]))
    assert kind == sliding.EVENT_PLANE
    assert who == 0
    assert 0.0 <= offset - x[0] - r <= 1e-9 * r
    assert math.atan2(x[0] - c[0], x[2] - c[2]) == pytest.approx(0.7, abs=1e-8)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("k", [0.0, 0.3])
def test_symmetric_groove_lift_off(mode, k):
    """From rest at the top of a horizontal groove between two equal spheres, both lift off
    together where 3 cos(s) - 2 = -2 alpha K (alpha = rho_g / d, the radial part of each normal:
    each adhesion pull adds alpha K g radially)."""
    terms = _kernel(sliding.groove_normal_terms, mode)
    coeffs = _kernel(sliding.groove_reaction_coefficients, mode)
    first = _kernel(sliding.circle_first_event, mode)
    speed = _kernel(sliding.speed2_coefficients, mode)
    d, half = 0.1, 0.06  # contact distance, half the distance between the support centres
    c0, c1 = np.array([-half, 0.0, 0.0]), np.array([half, 0.0, 0.0])
    axis = np.array([1.0, 0.0, 0.0])
    rho = math.sqrt(d * d - half * half)
    alpha0, beta0 = terms(0, 0, 0, *axis, rho, *c0, d)
    alpha1, beta1 = terms(0, 0, 0, *axis, rho, *c1, d)
    assert (alpha0, beta0, alpha1, beta1) == pytest.approx((0.8, 0.6, 0.8, -0.6), rel=1e-15)
    u, w = (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)
    n = coeffs(0.0, G, rho, u[2], w[2], axis[2], alpha0, beta0, k, alpha1, beta1, k)
    s, kind, _ = first(0.0, G, rho, math.pi, *speed(0.0, G, rho, u[2], w[2]), 2, *n)
    assert kind == sliding.EVENT_LIFT_OFF
    assert math.cos(s) == pytest.approx((2.0 - 2.0 * 0.8 * k) / 3.0, abs=1e-12)
    assert n[0] + n[1] * math.cos(s) == pytest.approx(n[3] + n[4] * math.cos(s), abs=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_a_touching_obstacle_overlapping_within_rounding_is_no_event_until_it_closes(mode):
    """An obstacle touching the moving sphere at the start and overlapping it by 8e-12 of the
    contact distance (the settle step takes contacts within 1e-9 of the smaller radius, as
    check() does). Grazed at that overlap all along (concentric with the support, so its gap
    stays what it was) it is no event, and the slide runs to its lift-off: it was an event at
    t = 0, slide after slide (a fine sphere grazing a fine one while sliding on a coarse one in
    Fig. 4's bed, K = 0, sphere 94,263). Left sideways, no event either; where the path closes
    on it, an event at once."""
    theta = 0.3
    c = np.array([0.0, 0.0, 1.0])
    p = c + RHO * np.array([math.sin(theta), 0.0, math.cos(theta)])
    v = np.array([0.0, 0.3, 0.0])
    overlap = 1.0 - 8e-12
    rr = 0.06
    cases = ((c, RHO / overlap, "none"),
             (p - rr * overlap * np.array([0.0, 1.0, 0.0]), rr, "none"),
             (p + rr * overlap * np.array([0.0, 1.0, 0.0]), rr, "event"))
    for obstacle, contact, expected in cases:
        t, q, _, kind, who = _slide(mode, p, v, c=c, spheres=[obstacle], rr=[contact],
                                    touching_spheres=[0])
        if expected == "none":
            assert kind == sliding.EVENT_LIFT_OFF
            assert t > 0.01
            assert np.linalg.norm(q - obstacle) >= contact * overlap * (1.0 - 1e-12)
        else:
            assert (kind, who) == (sliding.EVENT_SPHERE, 0)
            assert t < 1e-6
