"""Free-flight contact times (kernels/flight.py), jitted and interpreted (py_func), against
closed forms and a brute-force reference (dense sampling of the geometric gap, then bisection)."""

import math

import numpy as np
import pytest

from packbed.kernels import flight

MODES = ["jit", "python"]
G = 9.81


def _kernel(fn, mode):
    return fn if mode == "jit" else getattr(fn, "py_func", fn)  # plain under NUMBA_DISABLE_JIT


def _parabola(p0, v0, t):
    t = np.asarray(t, dtype=float)[..., None]
    return p0 + v0 * t - 0.5 * G * t**2 * np.array([0.0, 0.0, 1.0])


def _drag_path(p0, v0, tau, t):
    t = np.asarray(t, dtype=float)[..., None]
    v_inf = np.array([0.0, 0.0, -G * tau])
    return p0 + v_inf * t + tau * (v0 - v_inf) * (-np.expm1(-t / tau))


def _brute_first_touch(gap, t_max, samples=100_001, leaving=False):
    """First zero of gap(t) on [0, t_max] by dense sampling and bisection (inf if none); leaving:
    the samples before the gap first turns positive are the contact being left, not a touch."""
    t = np.linspace(0.0, t_max, samples)
    h = gap(t)
    if leaving:
        h[: np.flatnonzero(h > 0.0)[0]] = 1.0
    below = np.flatnonzero(h <= 0.0)
    if below.size == 0:
        return np.inf
    k = below[0]
    if k == 0:
        return 0.0
    lo, hi = t[k - 1], t[k]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if gap(np.array([mid]))[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return lo


def _aimed(rng, p0, c, rr):
    """A drag-free flight from p0 that passes within about 1.5 rr of c (hit or near miss)."""
    t_aim = rng.uniform(0.05, 0.4)
    aim = c + rng.normal(size=3) * rr
    return (aim - p0) / t_aim + np.array([0.0, 0.0, 0.5 * G * t_aim])


def _sphere_gap(p0, v0, c, rr, path=_parabola):
    return lambda t: np.linalg.norm(path(p0, v0, t) - c, axis=-1) - rr


def _call_sphere(fn, p0, v0, c, rr, t_max, released=False):
    return fn(*p0, *v0, G, *c, rr, t_max, released)


@pytest.mark.parametrize("mode", MODES)
def test_quadratic_roots_stable_and_degenerate(mode):
    roots = _kernel(flight.quadratic_roots, mode)
    assert roots(1.0, -3.0, 2.0) == (2, 1.0, 2.0)
    assert roots(0.0, 2.0, -1.0) == (1, 0.5, 0.5)
    assert roots(0.0, 0.0, 1.0)[0] == 0
    assert roots(1.0, 0.0, 1.0)[0] == 0
    # Tiny root next to a large one: the naive formula loses it to cancellation.
    n, x1, x2 = roots(1.0, -1e8, 1.0)
    assert n == 2
    assert x1 == pytest.approx(1e-8, rel=1e-15)
    assert x2 == pytest.approx(1e8, rel=1e-15)


@pytest.mark.parametrize("mode", MODES)
def test_vertical_drop_onto_a_sphere_and_the_floor(mode):
    """Straight down from height h onto the top of a sphere: t = sqrt(2 h / g)."""
    touch = _kernel(flight.sphere_touch_time, mode)
    plane = _kernel(flight.plane_touch_time, mode)
    r, big = 0.05, 0.05
    c = np.array([0.5, 0.5, 0.05])
    p0 = np.array([0.5, 0.5, 0.05 + r + big + 0.3])
    t = touch(*p0, 0.0, 0.0, 0.0, G, *c, r + big, 10.0, False)
    assert t == pytest.approx(math.sqrt(2 * 0.3 / G), rel=1e-14)
    assert np.linalg.norm(_parabola(p0, np.zeros(3), t) - c) - (r + big) >= -1e-14
    t_floor = plane(*p0, 0.0, 0.0, 0.0, G, 0.0, 0.0, 1.0, 0.0, r, 10.0, False)
    assert t_floor == pytest.approx(math.sqrt(2 * (p0[2] - r) / G), rel=1e-14)
    # No horizon: the same roots.
    assert plane(*p0, 0.0, 0.0, 0.0, G, 0.0, 0.0, 1.0, 0.0, r, np.inf, False) == t_floor
    assert touch(*p0, 0.0, 0.0, 0.0, G, *c, r + big, np.inf, False) == t
    assert touch(*p0, 1.0, 0.0, 0.0, G, *c, r + big, np.inf, False) == np.inf
    # Thrown up at speed w from the floor it comes back at 2 w / g; a horizon before that: none.
    thrown = plane(0.5, 0.5, r, 0.0, 0.0, 2.0, G, 0.0, 0.0, 1.0, 0.0, r, 10.0, False)
    assert thrown == pytest.approx(4.0 / G, rel=1e-14)
    assert plane(0.5, 0.5, r, 0.0, 0.0, 2.0, G, 0.0, 0.0, 1.0, 0.0, r, 0.3, False) == np.inf


@pytest.mark.parametrize("mode", MODES)
def test_random_sphere_contacts_match_brute_force(mode):
    """Random parabolas against random spheres: the first touch agrees with dense sampling, the
    gap at the returned time is not negative, and nothing before it overlaps."""
    touch = _kernel(flight.sphere_touch_time, mode)
    rng = np.random.default_rng(13)
    hits = 0
    cases = 100 if mode == "python" else 300
    for _ in range(cases):
        rr = rng.uniform(0.02, 0.2)
        c = np.zeros(3)
        p0 = rng.normal(size=3) * 0.3
        if np.linalg.norm(p0 - c) <= rr * 1.001:
            continue
        v0 = _aimed(rng, p0, c, rr)
        t_max = 0.6
        expected = _brute_first_touch(_sphere_gap(p0, v0, c, rr), t_max)
        got = _call_sphere(touch, p0, v0, c, rr, t_max)
        if np.isfinite(expected):
            hits += 1
            # The sampling step is 6e-6: a root it sees lies within one step of the true root.
            assert got == pytest.approx(expected, abs=7e-6)
            assert np.linalg.norm(_parabola(p0, v0, got) - c) - rr >= -1e-12 * rr
        elif np.isfinite(got):
            # Only a graze finer than the sampling may be found by the kernel alone.
            gap = np.linalg.norm(_parabola(p0, v0, got) - c) - rr
            assert abs(gap) <= 1e-9 * rr
    assert hits > cases // 4


@pytest.mark.parametrize("mode", MODES)
def test_grazing_tangency_is_a_touch(mode):
    """A parabola built tangent to the sphere at t* (velocity along the surface, curving away
    from it) touches at t* exactly once: a double root, found at t*, never stepped over. With the
    contact point moved out by 1e-6 it misses."""
    touch = _kernel(flight.sphere_touch_time, mode)
    rng = np.random.default_rng(2)
    rr = 0.1
    for _ in range(40):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        tangent = np.cross(n, rng.normal(size=3))
        tangent /= np.linalg.norm(tangent)
        # Speed large enough for the path to curve less than the sphere: |v|^2 > g rr n_z.
        speed = math.sqrt(G * rr * max(n[2], 0.0) + 0.5 + rng.uniform())
        t_star = rng.uniform(0.05, 0.3)
        a = np.array([0.0, 0.0, -G])
        for shift, touches in ((0.0, True), (1e-6, False)):
            p_star = (rr + shift) * n
            v0 = speed * tangent - a * t_star
            p0 = p_star - v0 * t_star - 0.5 * a * t_star**2
            got = _call_sphere(touch, p0, v0, np.zeros(3), rr, 1.0)
            if touches:
                assert got == pytest.approx(t_star, abs=1e-5)
                gap = np.linalg.norm(_parabola(p0, v0, got)) - rr
                assert -1e-12 * rr <= gap <= 1e-11 * rr
            else:
                assert got == np.inf or got > t_star + 1e-3


@pytest.mark.parametrize("mode", MODES)
def test_starting_in_contact(mode):
    """In contact at t = 0: closing is an event at 0; separating is not, and the return to the
    same sphere later is found; grazing, the curvature decides (|v|^2 against g rr n_z)."""
    touch = _kernel(flight.sphere_touch_time, mode)
    rr = 0.1
    top = np.array([0.0, 0.0, rr])
    # Closing: moving down into the sphere it sits on.
    assert _call_sphere(touch, top, np.array([0.0, 0.0, -0.1]), np.zeros(3), rr, 1.0) == 0.0
    # Separating straight up at w: lands back on the top at 2 w / g.
    got = _call_sphere(touch, top, np.array([0.0, 0.0, 1.0]), np.zeros(3), rr, 1.0)
    assert got == pytest.approx(2.0 / G, rel=1e-12)
    # Sideways along the top: slow curves into the sphere (event at 0), fast leaves it.
    slow = math.sqrt(G * rr) * 0.9
    fast = math.sqrt(G * rr) * 1.1
    assert _call_sphere(touch, top, np.array([slow, 0.0, 0.0]), np.zeros(3), rr, 1.0) == 0.0
    got = _call_sphere(touch, top, np.array([fast, 0.0, 0.0]), np.zeros(3), rr, 1.0)
    assert got == np.inf or got > 1e-3
    # A contact point off by rounding, separating at 30 degrees: not an event at 0.
    n = np.array([math.sin(0.5), 0.0, math.cos(0.5)])
    p0 = n * rr * (1.0 - 1e-15)
    v0 = 0.3 * n + 0.2 * np.array([math.cos(0.5), 0.0, -math.sin(0.5)])
    got = _call_sphere(touch, p0, v0, np.zeros(3), rr, 1.0)
    expected = _brute_first_touch(_sphere_gap(p0, v0, np.zeros(3), rr), 1.0, leaving=True)
    assert got > 1e-3
    assert got == pytest.approx(expected, abs=1e-5) if np.isfinite(expected) else got == np.inf
    # Rounding-size separation rate (a projected velocity): grazing, curvature decides.
    v_graze = np.array([math.cos(0.5), 0.0, -math.sin(0.5)]) * slow + 1e-17 * n
    assert _call_sphere(touch, p0, v_graze, np.zeros(3), rr, 1.0) == 0.0


@pytest.mark.parametrize("mode", MODES)
def test_released_contact_is_not_closed_at_zero(mode):
    """A contact the caller's support problem has let go (released) with a normal acceleration
    within that problem's tolerance of zero, w = -3e-11 g (beyond the flight's own ZERO_TOL
    scale): the flight does not close on it at t = 0 (unreleased, it does), and along the
    flight the gap stays within rounding of non-negative. Moving up instead (the third-order term
    -g v_z closing it), it still closes at t = 0."""
    touch = _kernel(flight.sphere_touch_time, mode)
    rr = 0.1
    for theta in (0.2, 0.6, 1.0):
        n = np.array([math.sin(theta), 0.0, math.cos(theta)])
        downhill = np.array([math.cos(theta), 0.0, -math.sin(theta)])
        v0 = math.sqrt(rr * G * (n[2] - 3e-11)) * downhill
        p0 = rr * n
        assert _call_sphere(touch, p0, v0, np.zeros(3), rr, 1.0) == 0.0
        got = _call_sphere(touch, p0, v0, np.zeros(3), rr, 1.0, released=True)
        assert got > 1e-3
        t = np.linspace(0.0, min(got, 1.0), 20_001)
        assert _sphere_gap(p0, v0, np.zeros(3), rr)(t).min() >= -1e-15 * rr
        assert _call_sphere(touch, p0, -v0, np.zeros(3), rr, 1.0, released=True) == 0.0


@pytest.mark.parametrize("mode", MODES)
def test_plane_contacts_match_brute_force(mode):
    plane = _kernel(flight.plane_touch_time, mode)
    rng = np.random.default_rng(4)
    r = 0.05
    for _ in range(200):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        offset = rng.uniform(-0.3, 0.0)
        p0 = rng.normal(size=3) * 0.1
        if n @ p0 - offset - r <= 1e-6:
            continue
        v0 = rng.normal(size=3)
        expected = _brute_first_touch(lambda t, n=n, o=offset, p=p0, v=v0: (
            _parabola(p, v, t) @ n - o - r), 1.0)
        got = plane(*p0, *v0, G, *n, offset, r, 1.0, False)
        if np.isfinite(expected):
            assert got == pytest.approx(expected, abs=1e-5)
            assert _parabola(p0, v0, got) @ n - offset - r >= -1e-14
        else:
            assert got == np.inf
    # Sliding along a vertical wall in contact: never an event; leaving it: none either.
    assert plane(r, 0.5, 0.5, 0.0, 1.0, 0.0, G, 1.0, 0.0, 0.0, 0.0, r, 1.0, False) == np.inf
    assert plane(r, 0.5, 0.5, 0.1, 1.0, 0.0, G, 1.0, 0.0, 0.0, 0.0, r, 1.0, False) == np.inf
    # Resting on the floor (in contact, no velocity): gravity closes it at once.
    assert plane(0.5, 0.5, r, 0.0, 0.0, 0.0, G, 0.0, 0.0, 1.0, 0.0, r, 1.0, False) == 0.0


@pytest.mark.parametrize("mode", MODES)
def test_drag_flight_closed_form(mode):
    """The drag flight solves dv/dt = -g e_z - v / tau (finite differences) and approaches the
    settling velocity -g tau; for tau -> infinity it is the parabola."""
    state = _kernel(flight.drag_state, mode)
    p0, v0 = np.array([0.1, 0.2, 0.3]), np.array([0.5, -0.4, 1.0])
    tau, t, h = 0.2, 0.3, 1e-5
    plus = np.array(state(*p0, *v0, G, tau, t + h))
    minus = np.array(state(*p0, *v0, G, tau, t - h))
    mid = np.array(state(*p0, *v0, G, tau, t))
    accel = (plus[3:] - minus[3:]) / (2 * h)
    assert accel == pytest.approx(np.array([0, 0, -G]) - mid[3:] / tau, rel=1e-7, abs=1e-7)
    assert (plus[:3] - minus[:3]) / (2 * h) == pytest.approx(mid[3:], rel=1e-7)
    far = state(*p0, *v0, G, tau, 50.0)
    assert far[5] == pytest.approx(-G * tau, rel=1e-12)
    slow = np.array(state(*p0, *v0, G, 1e6, t))
    assert slow[:3] == pytest.approx(_parabola(p0, v0, t), rel=1e-6)


@pytest.mark.parametrize("mode", MODES)
def test_drag_contacts_match_brute_force(mode):
    """With drag: random flights against spheres and planes agree with dense sampling."""
    touch = _kernel(flight.drag_sphere_touch_time, mode)
    plane = _kernel(flight.drag_plane_touch_time, mode)
    rng = np.random.default_rng(21)
    hits = 0
    cases = 50 if mode == "python" else 150
    for _ in range(cases):
        tau = rng.choice([0.01, 0.05, 0.5])
        rr = rng.uniform(0.02, 0.2)
        p0 = rng.normal(size=3) * 0.3
        if np.linalg.norm(p0) <= rr * 1.001:
            continue
        v0 = _aimed(rng, p0, np.zeros(3), rr)
        gap = _sphere_gap(p0, v0, np.zeros(3), rr, lambda p, v, t, tau=tau: _drag_path(
            p, v, tau, t))
        expected = _brute_first_touch(gap, 0.6)
        got = touch(*p0, *v0, G, tau, 0.0, 0.0, 0.0, rr, 0.6)
        assert got != -1.0
        if np.isfinite(expected):
            hits += 1
            assert got == pytest.approx(expected, abs=7e-6)
            assert gap(np.array([got]))[0] >= -1e-12 * rr
        elif np.isfinite(got):
            assert abs(gap(np.array([got]))[0]) <= 1e-9 * rr
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        offset = n @ p0 - rr - rng.uniform(0.001, 0.2)
        expected = _brute_first_touch(lambda t, n=n, o=offset, p=p0, v=v0, tau=tau, rr=rr: (
            _drag_path(p, v, tau, t) @ n - o - rr), 0.6)
        got = plane(*p0, *v0, G, tau, *n, offset, rr, 0.6)
        if np.isfinite(expected):
            assert got == pytest.approx(expected, abs=7e-6)
            assert _drag_path(p0, v0, tau, got) @ n - offset - rr >= -1e-14
        else:
            assert got == np.inf
    assert hits > cases // 6
    # On top of a sphere, thrown up: it comes back (drag shortens the flight below 2 w / g).
    back = touch(0.0, 0.0, 0.1, 0.0, 0.0, 1.0, G, 0.5, 0.0, 0.0, 0.0, 0.1, 1.0)
    assert 0.0 < back < 2.0 / G
    assert touch(0.0, 0.0, 0.1, 0.0, 0.0, -0.1, G, 0.5, 0.0, 0.0, 0.0, 0.1, 1.0) == 0.0
