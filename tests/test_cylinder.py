"""The tube's contact geometry (kernels/cylinder.py), jitted and interpreted (py_func), against
hand cases, dense sampling with bisection, mpmath and an independent force balance."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from packbed.kernels import cylinder, geometry

MODES = ["jit", "python"]
H_TOL = 1e-12
ROOT = Path(__file__).resolve().parents[1]


def _kernel(fn, mode):
    return fn if mode == "jit" else getattr(fn, "py_func", fn)  # plain under NUMBA_DISABLE_JIT


# ---------------------------------------------------------------------------------------------
# 1. gap, normal, containment, entry points


@pytest.mark.parametrize("mode", MODES)
def test_gap_normal_and_containment(mode):
    """The gap is rt - r minus the axis distance; the normal is its gradient (central
    differences); containment is the gap's sign with a tolerance."""
    gap = _kernel(cylinder.tube_gap, mode)
    normal = _kernel(cylinder.tube_normal, mode)
    inside = _kernel(cylinder.inside_tube, mode)
    assert gap(1.0, 2.0, 3.0, 1.0 + 1.2, 2.0 - 1.6, 0.5) == pytest.approx(0.5, abs=1e-15)
    assert normal(1.0, 2.0, 1.0 + 1.2, 2.0 - 1.6) == pytest.approx((-0.6, 0.8, 0.0), abs=1e-15)
    assert normal(1.0, 2.0, 1.0, 2.0) == (0.0, 0.0, 0.0)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(50):
        ax, ay = rng.normal(size=2)
        rt = rng.uniform(0.5, 5.0)
        r = rng.uniform(0.01, 0.4) * rt
        px, py = ax + rng.uniform(-rt, rt), ay + rng.uniform(-rt, rt)
        nx, ny, nz = normal(ax, ay, px, py)
        gx = (gap(ax, ay, rt, px + h, py, r) - gap(ax, ay, rt, px - h, py, r)) / (2 * h)
        gy = (gap(ax, ay, rt, px, py + h, r) - gap(ax, ay, rt, px, py - h, r)) / (2 * h)
        assert (nx, ny, nz) == pytest.approx((gx, gy, 0.0), abs=1e-8)
        assert math.hypot(nx, ny) == pytest.approx(1.0, abs=1e-15)
        g = gap(ax, ay, rt, px, py, r)
        assert inside(ax, ay, rt, px, py, r, 0.0) == (g >= 0.0)
        assert inside(ax, ay, rt, px, py, r, abs(g)) is True
    # On the wall exactly: inside with zero tolerance.
    assert inside(0.0, 0.0, 2.0, 1.5, 0.0, 0.5, 0.0)
    assert not inside(0.0, 0.0, 2.0, 1.5 + 1e-9, 0.0, 0.5, 1e-10)


@pytest.mark.parametrize("mode", MODES)
def test_entry_points_uniform_over_the_disc(mode):
    """Entry centres fill the disc of radius rt - r uniformly in area: (rad / (rt - r))^2 and
    the azimuth are uniform (chi-square on 10 x 8 equal-area cells), none outside; the jitted and
    interpreted kernels draw the same points from the same seed."""
    entry = _kernel(cylinder.tube_entry_point, mode)
    n = 40_000 if mode == "jit" else 8_000
    rng = np.random.default_rng(17)
    ax, ay, rt, r = 0.3, -0.2, 2.0, 0.25
    pts = np.array([entry(rng, ax, ay, rt, r) for _ in range(n)])
    dx, dy = pts[:, 0] - ax, pts[:, 1] - ay
    rad = np.hypot(dx, dy)
    assert rad.max() <= rt - r
    u = (rad / (rt - r)) ** 2
    phi = np.mod(np.arctan2(dy, dx), 2 * math.pi) / (2 * math.pi)
    counts, _, _ = np.histogram2d(u, phi, bins=(10, 8), range=((0, 1), (0, 1)))
    expected = n / 80
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 125.0  # 79 degrees of freedom: P(chi2 > 125) < 0.001
    # Same stream jitted and interpreted.
    fns = [_kernel(cylinder.tube_entry_point, m) for m in MODES]
    draws = [[f(g, ax, ay, rt, r) for _ in range(5)] for f, g in
             zip(fns, (np.random.default_rng(5), np.random.default_rng(5)), strict=True)]
    assert draws[0] == draws[1]


# ---------------------------------------------------------------------------------------------
# 2. the wall along an arc


def _arc_xy(q, rho, u, v, s):
    s = np.asarray(s, dtype=float)
    x = q[0] + rho * (np.cos(s) * u[0] + np.sin(s) * v[0])
    y = q[1] + rho * (np.cos(s) * u[1] + np.sin(s) * v[1])
    return x, y


def _arc_gap(axis, rw, q, rho, u, v, s):
    x, y = _arc_xy(q, rho, u, v, s)
    return rw - np.hypot(x - axis[0], y - axis[1])


def _root(mode, axis, rw, q, rho, u, v, s_lo, s_hi, h_tol=H_TOL, skip=0.0):
    fn = _kernel(cylinder.tube_arc_root, mode)
    return fn(axis[0], axis[1], rw, q[0], q[1], rho, u[0], u[1], v[0], v[1], s_lo, s_hi, h_tol,
              skip)


@pytest.mark.parametrize("mode", MODES)
def test_arc_coefficients_are_the_squared_axis_distance(mode):
    coeff = _kernel(cylinder.tube_arc_coefficients, mode)
    rng = np.random.default_rng(8)
    for _ in range(20):
        axis, q = rng.normal(size=2), rng.normal(size=3)
        u, v = np.linalg.qr(rng.normal(size=(3, 2)))[0].T
        rho, rw = rng.uniform(0.1, 2.0, size=2)
        a0, a1, b1, a2, b2 = coeff(axis[0], axis[1], rw, q[0], q[1], rho, u[0], u[1], v[0], v[1])
        s = rng.uniform(0, 2 * math.pi, size=7)
        x, y = _arc_xy(q, rho, u, v, s)
        direct = (x - axis[0]) ** 2 + (y - axis[1]) ** 2 - rw**2
        trig = a0 + a1 * np.cos(s) + b1 * np.sin(s) + a2 * np.cos(2 * s) + b2 * np.sin(2 * s)
        np.testing.assert_allclose(trig, direct, atol=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_arc_root_hand_cases(mode):
    """Closed-form roots: a vertical arc (x = 0.8 + 0.5 sin s reaches 1 at asin 0.4), a
    horizontal circle crossing the wall circle (law of cosines), a tiny rho, tangencies."""
    o = (0.0, 0.0)
    ez, ex = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)
    mx, my = (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)
    # Vertical arc: rolling over the top of a support towards +x (u = e_z, v = e_x).
    s = _root(mode, o, 1.0, (0.8, 0.0, 0.0), 0.5, ez, ex, 0.0, math.pi)
    assert s == pytest.approx(math.asin(0.4), abs=1e-15)
    # Horizontal circle about (0.5, 0) of radius 0.6, from x = -0.1 (u = -e_x) turning by -e_y:
    # the crossing |(0.5, 0) + 0.6 e| = 1 has cos(angle to e_x) = 0.65.
    s = _root(mode, o, 1.0, (0.5, 0.0, 0.0), 0.6, mx, my, 0.0, 2 * math.pi)
    assert s == pytest.approx(math.pi - math.acos(0.65), abs=1e-14)
    # Tiny rho: a support 1e-9 across, its arc 0.5e-9 from the wall: sin s = 0.5.
    s = _root(mode, o, 1.0, (1.0 - 0.5e-9, 0.0, 0.3), 1e-9, ez, ex, 0.0, math.pi, 1e-21)
    assert s == pytest.approx(math.pi / 6, abs=1e-6)
    # A vertical arc whose plane holds the axis direction only (u, v with no horizontal part
    # along the radius): x stays 0.9, the wall is never reached.
    assert _root(mode, o, 1.0, (0.9, 0.0, 0.0), 0.05, ez, (0.0, 0.0, -1.0), 0.0, 6.0) == np.inf
    # Internally tangent horizontal circle (double root at the angle pi): a touch there.
    s = _root(mode, o, 1.0, (0.5, 0.0, 0.0), 0.5, mx, my, 0.0, 2 * math.pi)
    assert s == pytest.approx(math.pi, abs=1e-5)
    # Tangent but 1e-9 inside: no contact; 1e-9 beyond: the first of two close roots.
    assert _root(mode, o, 1.0, (0.5 - 1e-9, 0.0, 0.0), 0.5, mx, my, 0.0, 2 * math.pi) == np.inf
    s = _root(mode, o, 1.0, (0.5 + 1e-9, 0.0, 0.0), 0.5, mx, my, 0.0, 2 * math.pi)
    # |(d - 0.5 cos s, -0.5 sin s)| = 1 with d = 0.5 + 1e-9: cos s = (d^2 - 0.75) / d.
    d = 0.5 + 1e-9
    expected = math.acos((d * d - 0.75) / d)
    assert s == pytest.approx(expected, abs=1e-9)
    assert _arc_gap(o, 1.0, (d, 0.0), 0.5, mx, my, s) == pytest.approx(0.0, abs=1e-13)
    # s_lo > 0: searched from 0.5 the root is the same; from past the overlap, none is left.
    s2 = _root(mode, o, 1.0, (d, 0.0, 0.0), 0.5, mx, my, 0.5, 2 * math.pi)
    assert s2 == pytest.approx(expected, abs=1e-9)
    assert _root(mode, o, 1.0, (d, 0.0, 0.0), 0.5, mx, my, math.pi + 0.01, 2 * math.pi) == np.inf


@pytest.mark.parametrize("mode", MODES)
def test_arc_root_starting_on_the_wall(mode):
    """Touching at s = 0: moving out (into the wall) is an event at 0; moving in skips the root
    at 0 and finds the next one; a released wall grazed at rounding rate is not re-entered at 0,
    one clearly re-entered is."""
    o = (0.0, 0.0)
    # Horizontal circle about (0.5, 0), radius 0.6, started on a crossing of the wall circle:
    # angle theta0 with cos theta0 = 0.65 from e_x. Going clockwise from there leaves the tube
    # (out, towards x = 1.1), anticlockwise enters it and meets the wall again at -theta0.
    th = math.acos(0.65)
    u = (math.cos(th), math.sin(th), 0.0)
    ccw = (-math.sin(th), math.cos(th), 0.0)
    cw = (math.sin(th), -math.cos(th), 0.0)
    q = (0.5, 0.0, 0.0)
    assert _root(mode, o, 1.0, q, 0.6, u, cw, 0.0, math.pi) == 0.0
    s = _root(mode, o, 1.0, q, 0.6, u, ccw, 0.0, 2 * math.pi)
    assert s == pytest.approx(2 * math.pi - 2 * th, abs=1e-12)
    s = _root(mode, o, 1.0, q, 0.6, u, ccw, 0.0, 2 * math.pi, skip=1e-9)
    assert s == pytest.approx(2 * math.pi - 2 * th, abs=1e-12)
    # Rolling along the wall exactly (a horizontal circle on it): the gap stays zero, no event.
    assert _root(mode, o, 1.0, (0.0, 0.0, 0.0), 1.0, (1.0, 0, 0), (0, 1.0, 0), 0.0, 6.0) == np.inf
    # Vertical arc from on the wall, tangent to it and curving inwards: no event; curving
    # outwards (over a support outside the reach of the tube): an event at 0.
    assert _root(mode, o, 1.0, (0.5, 0.0, 0.0), 0.5, (1.0, 0, 0), (0, 0, 1.0), 0.0, 3.0) == np.inf
    assert _root(mode, o, 1.0, (1.5, 0.0, 0.0), 0.5, (-1.0, 0, 0), (0, 0, 1.0), 0.0, 3.0) == 0.0
    # Released and grazing (closing at 1e-14 per radian: rounding): the root at 0 is skipped.
    v = (1e-14, 0.0, math.sqrt(1 - 1e-28))
    s = _root(mode, o, 1.0, (0.5, 0.0, 0.0), 0.5, (1.0, 0, 0), v, 0.0, 3.0, skip=1e-9)
    assert s == np.inf or s > 1e-9
    v = (1e-3, 0.0, math.sqrt(1 - 1e-6))
    s = _root(mode, o, 1.0, (0.5, 0.0, 0.0), 0.5, (1.0, 0, 0), v, 0.0, 3.0, skip=1e-9)
    assert s == 0.0


def _orthonormal(rng, kind):
    if kind == "horizontal":
        a = rng.uniform(0, 2 * math.pi)
        return np.array([math.cos(a), math.sin(a), 0.0]), np.array([-math.sin(a), math.cos(a),
                                                                    0.0])
    if kind == "vertical":
        a = rng.uniform(0, 2 * math.pi)
        h = np.array([math.cos(a), math.sin(a), 0.0])
        b = rng.uniform(0, 2 * math.pi)
        u = math.cos(b) * h + math.sin(b) * np.array([0.0, 0.0, 1.0])
        v = -math.sin(b) * h + math.cos(b) * np.array([0.0, 0.0, 1.0])
        return u, v
    u, v = np.linalg.qr(rng.normal(size=(3, 2)))[0].T
    return u, v


def _adversarial_arc(rng):
    """An arc reaching the wall circle rw = 1 about the origin at a random s*: crossing it,
    tangent to it (N, the curvature direction, random normal to the tangent), or missing it
    by a tiny margin either way; horizontal, vertical or general planes, rho from 1e-9 to 2."""
    rho = 10 ** rng.uniform(-9, 0.3)
    theta = rng.uniform(0, 2 * math.pi)
    e = np.array([math.cos(theta), math.sin(theta), 0.0])
    s_star = rng.uniform(0.05, 2 * math.pi)
    eps = rng.choice([0.0, 1e-15, -1e-15, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6])
    kind = rng.choice(["tangent", "horizontal", "vertical", "general"])
    if kind == "tangent":
        t = np.array([-math.sin(theta), math.cos(theta), 0.0]) * rng.normal() + np.array(
            [0.0, 0.0, rng.normal()])
        t /= np.linalg.norm(t)
        n = np.cross(t, rng.normal(size=3))
        n /= np.linalg.norm(n)
        u = -math.cos(s_star) * n - math.sin(s_star) * t
        v = -math.sin(s_star) * n + math.cos(s_star) * t
    else:
        u, v = _orthonormal(rng, kind)
    p_star = (1.0 + eps) * e
    q = p_star - rho * (math.cos(s_star) * u + math.sin(s_star) * v)
    s_hi = rng.uniform(s_star, 2 * math.pi) if rng.random() < 0.7 else rng.uniform(0.0, s_star)
    return q, rho, u, v, max(s_hi, 1e-3)


def _first_sign_change(gap, s_hi, n=200_001):
    """(root, first, s, g): the first grid point `first` where the gap is below -1e-13, and the
    root before it refined by bisection (inf, inf if none); s, g the grid and its gaps."""
    s = np.linspace(0.0, s_hi, n)
    g = gap(s)
    below = np.flatnonzero(g < -1e-13)
    if below.size == 0:
        return np.inf, np.inf, s, g
    k = below[0]
    if k == 0:
        return 0.0, 0.0, s, g
    lo, hi = s[k - 1], s[k]
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if gap(np.array([mid]))[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return lo, s[k], s, g


@pytest.mark.parametrize("mode", MODES)
def test_arc_root_never_steps_over_a_root(mode):
    """Adversarial random arcs (crossings, tangencies within 1e-15..1e-6, tiny rho, horizontal
    and vertical planes, arcs up to a full turn): the kernel's root is never past the first grid
    point in overlap, the gap there is zero within rounding, and no grid point before it is in
    overlap; transversal roots agree with bisection to 1e-9 (and mpmath to 1e-12)."""
    mpmath = pytest.importorskip("mpmath")
    rng = np.random.default_rng(2026)
    o = (0.0, 0.0)
    n_arcs = 300 if mode == "jit" else 100
    hits = grazes = 0
    for _ in range(n_arcs):
        q, rho, u, v, s_hi = _adversarial_arc(rng)
        if _arc_gap(o, 1.0, q, rho, u, v, 0.0) <= 1e-9:
            continue

        def gap(s, q=q, rho=rho, u=u, v=v):
            return _arc_gap(o, 1.0, q, rho, u, v, s)

        ref, first, grid, g = _first_sign_change(gap, s_hi)
        got = _root(mode, o, 1.0, q, rho, u, v, 0.0, s_hi)
        assert got <= first
        if got < np.inf:
            assert gap(np.array([got]))[0] == pytest.approx(0.0, abs=4e-12 + 1e-15 / rho)
            before = grid < got - 1e-12
            assert g[before].min(initial=np.inf) > -1e-11
        if ref < np.inf and got < np.inf:
            slope = (gap(np.array([ref + 1e-7]))[0] - gap(np.array([ref - 1e-7]))[0]) / 2e-7
            tol = 1e-13 + 1e-15 / max(abs(slope), 1e-300)  # rounding of the gap, in s
            if got < ref - tol:
                # An earlier touch: a graze within the touch tolerance, not a crossing.
                grazes += 1
                assert gap(np.array([got]))[0] <= H_TOL
            elif abs(slope) > 1e-3 * rho:
                hits += 1
                assert got == pytest.approx(ref, abs=tol)
                with mpmath.workdps(40):
                    def f(s, q=q, rho=rho, u=u, v=v):
                        x = q[0] + rho * (mpmath.cos(s) * u[0] + mpmath.sin(s) * v[0])
                        y = q[1] + rho * (mpmath.cos(s) * u[1] + mpmath.sin(s) * v[1])
                        return x * x + y * y - 1
                    exact = mpmath.findroot(f, (ref - 1e-7, ref + 1e-7), solver="anderson")
                assert got == pytest.approx(float(exact), abs=tol)
            else:
                grazes += 1
    assert hits > (60 if mode == "jit" else 15)
    assert grazes > (3 if mode == "jit" else 0)


# ---------------------------------------------------------------------------------------------
# 3. the groove of the wall and a support sphere


def _random_groove(rng):
    """A tube (axis, rw = rt - r), a support c inside it and the contact distance rs = R + r,
    with the groove curve existing at some azimuths: (axis, rw, c, rs, r)."""
    axis = rng.normal(size=2)
    r = rng.uniform(0.05, 0.5)
    big = rng.uniform(0.2, 2.0) * r
    rt = max(r, big) + rng.uniform(0.3, 3.0)
    rho_c = rng.uniform(0.0, rt - big)
    a = rng.uniform(0, 2 * math.pi)
    c = np.array([axis[0] + rho_c * math.cos(a), axis[1] + rho_c * math.sin(a),
                  rng.uniform(big, 3.0)])
    return axis, rt - r, c, big + r, r


def _phi_on_groove(rng, axis, rw, c, rs):
    """An azimuth where the groove exists (the horizontal distance to c below rs), or None."""
    phis = rng.uniform(-math.pi, math.pi, size=64)
    d2 = (axis[0] + rw * np.cos(phis) - c[0]) ** 2 + (axis[1] + rw * np.sin(phis) - c[1]) ** 2
    ok = np.flatnonzero(d2 < rs * rs * (1 - 1e-6))
    return phis[ok[0]] if ok.size else None


def _np_groove(axis, rw, c, rs, branch, phi):
    phi = np.asarray(phi, dtype=float)
    x = axis[0] + rw * np.cos(phi)
    y = axis[1] + rw * np.sin(phi)
    w2 = rs * rs - (x - c[0]) ** 2 - (y - c[1]) ** 2
    return np.stack([x, y, c[2] + branch * np.sqrt(np.maximum(w2, 0.0))], axis=-1), w2


def _np_forces(axis, rw, c, rs, p):
    """Forces and motion of the two-contact quasi-static step, solved by numpy: delta = -e_z +
    f_s n_s + f_w n_w orthogonal to n_s and n_w (the Gram system)."""
    ns = (p - c) / rs
    nw = np.array([axis[0] - p[0], axis[1] - p[1], 0.0])
    nw /= np.linalg.norm(nw)
    n = np.stack([ns, nw])
    f = np.linalg.solve(n @ n.T, n @ np.array([0.0, 0.0, 1.0]))
    return f, -np.array([0.0, 0.0, 1.0]) + f @ n


def _groove_args(axis, rw, c, rs):
    return axis[0], axis[1], rw, c[0], c[1], c[2], rs


@pytest.mark.parametrize("mode", MODES)
def test_groove_curve_forces_and_downhill(mode):
    """The groove point lies on both surfaces; the forces are numpy's solution of the Gram
    system, and the motion they leave is along the curve, downhill in groove_downhill's sense."""
    point = _kernel(cylinder.groove_point, mode)
    forces = _kernel(cylinder.groove_forces, mode)
    downhill = _kernel(cylinder.groove_downhill, mode)
    rng = np.random.default_rng(41)
    checked = 0
    for _ in range(200):
        axis, rw, c, rs, _ = _random_groove(rng)
        phi = _phi_on_groove(rng, axis, rw, c, rs)
        if phi is None:
            continue
        args = _groove_args(axis, rw, c, rs)
        for branch in (1.0, -1.0):
            x, y, z, exists = point(*args, branch, phi)
            p = np.array([x, y, z])
            assert exists
            assert np.linalg.norm(p - c) == pytest.approx(rs, rel=1e-12)
            assert math.hypot(x - axis[0], y - axis[1]) == pytest.approx(rw, rel=1e-13)
            f, delta = _np_forces(axis, rw, c, rs, p)
            assert forces(*args, branch, phi) == pytest.approx(tuple(f), rel=1e-8, abs=1e-9)
            h = 1e-6
            p_plus = _np_groove(axis, rw, c, rs, branch, phi + h)[0]
            p_minus = _np_groove(axis, rw, c, rs, branch, phi - h)[0]
            tangent = (p_plus - p_minus) / (2 * h)
            cross = np.cross(delta, tangent) / np.linalg.norm(tangent)
            assert np.linalg.norm(cross) < 1e-5 * max(1.0, np.linalg.norm(delta))
            sense = downhill(*args, branch, phi)
            if abs(delta @ tangent) > 1e-6 * np.linalg.norm(tangent):
                assert sense == np.sign(delta @ tangent)
                assert sense == -np.sign(p_plus[2] - p_minus[2])
                checked += 1
    assert checked > 100


@pytest.mark.parametrize("mode", MODES)
def test_groove_end_hand_cases(mode):
    """A 3-4-5 column (D/d = 1.8): the lowest point, a rest on the support and the wall. A
    support near the wall: released at its equator, cos(psi_b) = 0.875. A support smaller than
    the moving sphere between it and the wall: the wall is released at once."""
    end = _kernel(cylinder.groove_end, mode)
    rest = _kernel(cylinder.groove_rest, mode)
    # d = 1 (r = R = 0.5), rt = 0.9: support on the floor against the wall at azimuth pi.
    args = (0.0, 0.0, 0.4, -0.4, 0.0, 0.5, 1.0)
    phi_end, kind = end(*args, 1.0, -2.0, 1.0)
    assert kind == cylinder.GROOVE_LOWEST
    assert phi_end == pytest.approx(0.0, abs=1e-15)
    ok, f_s, f_w = rest(*args, phi_end)
    assert ok
    assert f_s == pytest.approx(1 / 0.6)
    assert f_w == pytest.approx(0.8 / 0.6)
    assert not rest(*args, -0.3)[0]  # on the way down: not at rest
    # On the top of that support (azimuth pi) the wall carries nothing: released at once.
    assert end(*args, 1.0, math.pi, -1.0) == (math.pi, cylinder.GROOVE_WALL_RELEASE)
    # A support nearer the axis (rho_c = 0.2): from the top the tie sense decides.
    phi_end, kind = end(0.0, 0.0, 0.4, -0.2, 0.0, 0.5, 1.0, 1.0, math.pi, -1.0)
    assert kind == cylinder.GROOVE_LOWEST
    assert phi_end == pytest.approx(0.0, abs=1e-15)
    phi_end, kind = end(0.0, 0.0, 0.4, -0.2, 0.0, 0.5, 1.0, 1.0, math.pi, 1.0)
    assert kind == cylinder.GROOVE_LOWEST
    assert phi_end == pytest.approx(2 * math.pi, abs=1e-15)
    # rw = 2, support at rho_c = 1.5, rs = 1: d^2 = 6.25 - 6 cos(psi) = 1 at cos(psi) = 0.875.
    args = (0.0, 0.0, 2.0, 1.5, 0.0, 1.0, 1.0)
    phi_end, kind = end(*args, 1.0, 0.2, 1.0)
    assert kind == cylinder.GROOVE_SUPPORT_RELEASE
    assert phi_end == pytest.approx(math.acos(0.875), abs=1e-14)
    phi_end, kind = end(*args, 1.0, -0.2, 1.0)
    assert phi_end == pytest.approx(-math.acos(0.875), abs=1e-14)
    # r = 0.5, R = 0.2 at rho_c = 1.2 (rt = 1.5, rw = 1): rw - rho_c cos(psi) < 0 near psi = 0.
    args = (0.0, 0.0, 1.0, 1.2, 0.0, 0.3, 0.7)
    assert end(*args, 1.0, 0.1, 1.0) == (0.1, cylinder.GROOVE_WALL_RELEASE)
    # The lower branch carries no load: released where it starts.
    assert end(0.0, 0.0, 2.0, 1.5, 0.0, 1.0, 1.0, -1.0, 0.2, 1.0) == (
        0.2, cylinder.GROOVE_SUPPORT_RELEASE)
    # A support on the axis: the curve is level, the sphere stays (a neutral rest).
    args = (0.0, 0.0, 0.4, 0.0, 0.0, 0.5, 1.0)
    assert end(*args, 1.0, 0.7, 1.0) == (0.7, cylinder.GROOVE_LOWEST)
    assert rest(*args, 0.7)[0]


@pytest.mark.parametrize("mode", MODES)
def test_groove_end_matches_dense_sampling(mode):
    """Walking the curve downhill on a fine grid from phi0, z decreases and both forces (numpy's
    Gram solve) stay positive up to groove_end's phi_end, and no further."""
    end = _kernel(cylinder.groove_end, mode)
    downhill = _kernel(cylinder.groove_downhill, mode)
    rng = np.random.default_rng(43)
    checked = 0
    for _ in range(300):
        axis, rw, c, rs, _ = _random_groove(rng)
        phi0 = _phi_on_groove(rng, axis, rw, c, rs)
        if phi0 is None:
            continue
        args = _groove_args(axis, rw, c, rs)
        p0 = _np_groove(axis, rw, c, rs, 1.0, phi0)[0]
        f0, _ = _np_forces(axis, rw, c, rs, p0)
        sense = downhill(*args, 1.0, phi0)
        if f0.min() <= 1e-6 or sense == 0:
            continue
        phi_end, kind = end(*args, 1.0, phi0, 1.0)
        assert np.sign(phi_end - phi0) == sense
        phis = phi0 + sense * np.linspace(0.0, 2 * math.pi, 400_001)
        p, w2 = _np_groove(axis, rw, c, rs, 1.0, phis)
        dz = np.diff(p[:, 2])
        # First grid step that rises, or leaves the curve (past the support's equator).
        stop = np.flatnonzero((dz > 0.0) | (w2[1:] < 0.0))
        k = stop[0] if stop.size else len(phis) - 1
        assert abs(phis[k] - phi_end) <= 3 * abs(phis[1] - phis[0])
        expected = cylinder.GROOVE_SUPPORT_RELEASE if w2[k + 1] < 0.0 else cylinder.GROOVE_LOWEST
        assert kind == expected
        for j in np.linspace(0, k - 2, 5).astype(int):
            f, _ = _np_forces(axis, rw, c, rs, p[j])
            assert f.min() > 0.0
        checked += 1
    assert checked > 50


@pytest.mark.parametrize("mode", MODES)
def test_groove_floor_root(mode):
    """The floor reached on the groove path: closed form against bisection of z(phi) - r."""
    floor = _kernel(cylinder.groove_floor_root, mode)
    # A large sphere (r = 0.5, rt = 1.5) on a small support (R = 0.1, on the floor, 0.6 from
    # the axis): z = r where d^2 = 0.2, cos(psi) = (1.36 - 0.2) / 1.2.
    r, big = 0.5, 0.1
    axis, rw = (0.0, 0.0), 1.0
    c = np.array([0.6, 0.0, big])
    rs = r + big
    args = _groove_args(axis, rw, c, rs)
    phi0 = 0.05
    phi_end, _kind = cylinder.groove_end(*args, 1.0, phi0, 1.0)
    got = floor(*args, 1.0, r, phi0, phi_end)
    lo, hi = phi0, phi_end
    assert _np_groove(axis, rw, c, rs, 1.0, hi)[0][2] < r
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _np_groove(axis, rw, c, rs, 1.0, mid)[0][2] > r:
            lo = mid
        else:
            hi = mid
    assert got == pytest.approx(lo, abs=1e-13)
    assert got == pytest.approx(math.acos(1.16 / 1.2), abs=1e-13)
    assert floor(*args, 1.0, 0.01, phi0, phi_end) == np.inf  # a floor it never reaches
    assert floor(*args, 1.0, 10.0, phi0, phi_end) == phi0  # starting below it
    assert floor(*args, 1.0, r, -phi0, -phi_end) == pytest.approx(-lo, abs=1e-13)


def _groove_gap_np(axis, rw, c, rs, b, rr, phi):
    p, _ = _np_groove(axis, rw, c, rs, 1.0, phi)
    return np.linalg.norm(p - b, axis=-1) - rr


@pytest.mark.parametrize("mode", MODES)
def test_groove_sphere_root_level_circle(mode):
    """A support on the axis makes the groove a level circle: the contact with a sphere at the
    same height is the law of cosines, to rounding."""
    root = _kernel(cylinder.groove_sphere_root, mode)
    rw, rs, cz = 0.4, 1.0, 0.5
    z = cz + math.sqrt(rs * rs - rw * rw)
    b = (0.9 * math.cos(1.0), 0.9 * math.sin(1.0), z)
    rr = 0.7
    # |p - b|^2 = rw^2 + 0.81 - 2 rw 0.9 cos(phi - 1) = rr^2
    expected = 1.0 - math.acos((rw * rw + 0.81 - rr * rr) / (2 * rw * 0.9))
    phi, exhausted = root(0.0, 0.0, rw, 0.0, 0.0, cz, rs, 1.0, *b, rr, -1.0, 1.0, H_TOL, 0.0)
    assert not exhausted
    assert phi == pytest.approx(expected, abs=1e-11)
    # Backwards from 3 (decreasing phi) it meets the other side, 1 + acos(...).
    phi, _ = root(0.0, 0.0, rw, 0.0, 0.0, cz, rs, 1.0, *b, rr, 3.0, 1.0, H_TOL, 0.0)
    assert phi == pytest.approx(2.0 - expected, abs=1e-11)
    # Too short a path: none.
    assert root(0.0, 0.0, rw, 0.0, 0.0, cz, rs, 1.0, *b, rr, -1.0, 0.0, H_TOL, 0.0)[0] == np.inf
    # Starting in contact: closing (towards b) is a contact at once, leaving is searched on.
    phi, _ = root(0.0, 0.0, rw, 0.0, 0.0, cz, rs, 1.0, *b, rr, expected, 1.0, H_TOL, 0.0)
    assert phi == expected
    phi, _ = root(0.0, 0.0, rw, 0.0, 0.0, cz, rs, 1.0, *b, rr, expected, -1.0, H_TOL, 1e-9)
    assert phi == np.inf


@pytest.mark.parametrize("mode", MODES)
def test_groove_sphere_root_never_steps_over(mode):
    """Random grooves and spheres placed to hit, graze or just miss the downhill path (near its
    end, where z(phi) turns vertical at a support's equator, too): the root is never past the
    first grid point in overlap, its gap lies in [-rounding, h_tol], and crossings agree with
    bisection."""
    root = _kernel(cylinder.groove_sphere_root, mode)
    rng = np.random.default_rng(47)
    hits = misses = 0
    for _ in range(300 if mode == "jit" else 80):
        axis, rw, c, rs, r = _random_groove(rng)
        phi0 = _phi_on_groove(rng, axis, rw, c, rs)
        if phi0 is None:
            continue
        args = _groove_args(axis, rw, c, rs)
        p0 = _np_groove(axis, rw, c, rs, 1.0, phi0)[0]
        if _np_forces(axis, rw, c, rs, p0)[0].min() <= 1e-6:
            continue
        phi_end, _ = cylinder.groove_end(*args, 1.0, phi0, 1.0)
        # A sphere touching the path at a random point (near its end half the time), moved off
        # along a random direction by a margin from -1e-6 to 1e-6 of the contact distance.
        frac = rng.uniform(0.0, 1.0) if rng.random() < 0.5 else 1.0 - 10 ** rng.uniform(-8, -1)
        target = _np_groove(axis, rw, c, rs, 1.0, phi0 + frac * (phi_end - phi0))[0]
        rb = rng.uniform(0.1, 2.0) * r
        rr = r + rb
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        margin = rng.choice([0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6, 0.1, -0.1])
        b = target + (rr * (1 + margin)) * direction
        if _groove_gap_np(axis, rw, c, rs, b, rr, phi0) <= 1e-9:
            continue
        phi, exhausted = root(*args, 1.0, *b, rr, phi0, phi_end, H_TOL, 0.0)
        assert not exhausted
        phis = np.linspace(phi0, phi_end, 200_001)
        g = _groove_gap_np(axis, rw, c, rs, b, rr, phis)
        below = np.flatnonzero(g < -1e-12)
        if below.size:
            k = below[0]
            assert (phi - phis[k]) * np.sign(phi_end - phi0) <= 0.0
        if phi == np.inf:
            misses += 1
            assert not below.size
            continue
        g_phi = _groove_gap_np(axis, rw, c, rs, b, rr, phi)
        # Within h_tol, or within the move of one float step of phi (where the curve turns
        # vertical at a support's equator, one step of phi moves the centre by more than h_tol).
        ulp_move = np.linalg.norm(_np_groove(axis, rw, c, rs, 1.0, np.nextafter(phi, phi_end))[0]
                                  - _np_groove(axis, rw, c, rs, 1.0, phi)[0])
        assert -1e-13 <= g_phi <= H_TOL + ulp_move
        before = (phis - phi) * np.sign(phi_end - phi0) < 0.0
        assert g[before].min(initial=np.inf) > -1e-12
        if below.size:
            lo, hi = phis[k - 1], phis[k]
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                if _groove_gap_np(axis, rw, c, rs, b, rr, mid) > 0.0:
                    lo = mid
                else:
                    hi = mid
            slope = abs(g[k] - g[k - 1]) / abs(phis[1] - phis[0])
            if slope > 1e-3 and (phi - lo) * np.sign(phi_end - phi0) > -1e-6:
                hits += 1
                assert phi == pytest.approx(lo, abs=H_TOL / slope + 1e-13)
    assert hits > (40 if mode == "jit" else 10)
    assert misses > (5 if mode == "jit" else 1)


# ---------------------------------------------------------------------------------------------
# 4. rests with the wall as a support


def _normals(*rows):
    n = np.zeros((geometry.MAX_CONTACTS, 3))
    for k, row in enumerate(rows):
        n[k] = np.asarray(row) / np.linalg.norm(row)
    return n


@pytest.mark.parametrize("mode", MODES)
def test_rest_on_the_wall_and_two_spheres(mode):
    """A sphere at azimuth 0 against the wall (rt = 1, r = 0.25) on two supports placed
    symmetrically about the x-axis: by symmetry f_1 = f_2 = 1 / (2 n_z) and f_w = n_x / n_z
    (n the unit normal of a support, n_x its component towards the wall). With the supports
    farther out than the sphere (n_x < 0) the wall would have to pull: no rest, it rolls in."""
    rest = _kernel(cylinder.wall_rest_forces, mode)
    solve = _kernel(geometry.solve_supports, mode)
    r, rb = 0.25, 0.25
    p = np.array([0.75, 0.0, 1.0])
    for x1, stable in ((0.55, True), (0.8, False)):
        # Supports at (x1, +-y1, z1) touching p: (0.75 - x1)^2 + y1^2 + (1 - z1)^2 = 0.25.
        y1 = 0.3
        z1 = 1.0 - math.sqrt((r + rb) ** 2 - (0.75 - x1) ** 2 - y1**2)
        c1, c2 = np.array([x1, y1, z1]), np.array([x1, -y1, z1])
        n = (p - c1) / (r + rb)
        ok, f_w, f_1, f_2 = rest(0.0, 0.0, *p, *c1, *c2)
        assert ok == stable
        assert (f_1, f_2) == pytest.approx((1 / (2 * n[2]), 1 / (2 * n[2])), rel=1e-13)
        assert f_w == pytest.approx(n[0] / n[2], rel=1e-13)
        # The engine's support problem with the wall's normal at p agrees.
        wall = cylinder.tube_normal(0.0, 0.0, p[0], p[1])
        m, a0, a1, a2, g0, g1, g2, *_ = solve(_normals(wall, p - c1, p - c2), 3)
        if stable:
            assert (m, a0, a1, a2) == (geometry.REST, 0, 1, 2)
            assert (g0, g1, g2) == pytest.approx((f_w, f_1, f_2), rel=1e-12)
        else:
            assert m == geometry.TWO_SUPPORTS  # rolls off the wall in the groove of the two
            assert (a0, a1) == (1, 2)


@pytest.mark.parametrize("mode", MODES)
def test_rest_on_the_wall_and_two_wall_spheres(mode):
    """Three equal spheres (r = 0.25) all touching the wall of rt = 1: two on the floor at
    azimuths +-alpha, sin(alpha / 2) = 0.3, the third on them at azimuth 0. In a box the three
    centres would lie in the wall's plane and the wall carry nothing (a tie); the tube's
    curvature sets the supports inwards by rw (1 - cos alpha) = 0.135, so the wall carries
    f_w = 0.135 / sqrt(0.0475) (the 2 x 0.5 contact distance, chord 0.45 apart)."""
    rest = _kernel(cylinder.wall_rest_forces, mode)
    rw = 0.75
    alpha = 2 * math.asin(0.3)
    c1 = (rw * math.cos(alpha), rw * math.sin(alpha), 0.25)
    c2 = (rw * math.cos(alpha), -rw * math.sin(alpha), 0.25)
    p = (rw, 0.0, 0.25 + math.sqrt(0.0475))
    for c in (c1, c2):
        assert math.dist(p, c) == pytest.approx(0.5, abs=1e-15)
        assert cylinder.tube_gap(0.0, 0.0, 1.0, c[0], c[1], 0.25) == pytest.approx(0.0, abs=1e-15)
    ok, f_w, f_1, f_2 = rest(0.0, 0.0, *p, *c1, *c2)
    assert ok
    n_z = math.sqrt(0.0475) / 0.5
    assert (f_1, f_2) == pytest.approx((1 / (2 * n_z), 1 / (2 * n_z)), rel=1e-12)
    assert f_w == pytest.approx(0.135 / math.sqrt(0.0475), rel=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_rest_on_the_wall_and_one_sphere(mode):
    """D/d = 1.8 (the column of a narrow tube): a sphere on a support that leans against the
    wall opposite, at the lowest point of their groove, 3-4-5 triangle: held by the two alone
    (f_s = 1 / 0.6, f_w = 0.8 / 0.6). The support problem, first order, sees gravity balanced
    by two supports (delta = 0) as on the top of a groove; groove_rest tells it is a rest: z
    rises on both sides along the groove. On the floor the wall and the floor hold it."""
    rest = _kernel(cylinder.groove_rest, mode)
    solve = _kernel(geometry.solve_supports, mode)
    point = _kernel(cylinder.groove_point, mode)
    args = (0.0, 0.0, 0.4, -0.4, 0.0, 0.5, 1.0)
    x, y, z, _ = point(*args, 1.0, 0.0)
    assert (x, y, z) == pytest.approx((0.4, 0.0, 1.1), abs=1e-15)
    ok, f_s, f_w = rest(*args, 0.0)
    assert ok
    assert (f_s, f_w) == pytest.approx((1 / 0.6, 0.8 / 0.6), rel=1e-14)
    wall = cylinder.tube_normal(0.0, 0.0, x, y)
    m, _, _, _, g0, g1, _, dx, dy, dz = solve(_normals((0.8, 0.0, 0.6), wall), 2)
    assert m == geometry.TWO_SUPPORTS
    assert (g0, g1) == pytest.approx((f_s, f_w), rel=1e-12)
    assert math.sqrt(dx * dx + dy * dy + dz * dz) <= geometry.DELTA_TOL
    for h in (1e-3, -1e-3):
        assert point(*args, 1.0, h)[2] > z
        assert not rest(*args, h)[0]
    # On the floor against the wall: the floor alone carries the weight, nothing moves.
    m, a0, _, _, g0, _, _, dx, dy, dz = solve(_normals(wall, (0.0, 0.0, 1.0)), 2)
    assert (m, a0, g0) == (geometry.ONE_SUPPORT, 1, 1.0)
    assert (dx, dy, dz) == (0.0, 0.0, 0.0)


def test_groove_path_bounds_hold():
    """The two bounds the contact search rests on, checked numerically on random downhill
    paths: the curve's curvature (finite differences) stays below (1 / rs + 1 / rw) / sin(gamma)
    with gamma at the path's ends, and _length_bound is never below the arc length (summed over
    a fine subdivision) between two of its points."""
    rng = np.random.default_rng(53)
    checked = 0
    for _ in range(300):
        axis, rw, c, rs, _ = _random_groove(rng)
        phi0 = _phi_on_groove(rng, axis, rw, c, rs)
        if phi0 is None:
            continue
        args = _groove_args(axis, rw, c, rs)
        p0 = _np_groove(axis, rw, c, rs, 1.0, phi0)[0]
        if _np_forces(axis, rw, c, rs, p0)[0].min() <= 1e-6:
            continue
        phi1, _ = cylinder.groove_end(*args, 1.0, phi0, 1.0)
        ks = []
        for phi in (phi0, phi1):
            psi = cylinder._psi(axis[0], axis[1], c[0], c[1], phi)
            rho_c = math.hypot(c[0] - axis[0], c[1] - axis[1])
            ks.append(-(rw - rho_c * math.cos(psi)) / rs)
        sin_gamma = math.sqrt(max(1 - max(k * k for k in ks), 0.0))
        if sin_gamma < 1e-3:
            continue
        kappa = (1 / rs + 1 / rw) / sin_gamma
        # Arc-length parametrised samples away from the branch point (finite differences).
        phis = np.linspace(phi0, phi0 + 0.98 * (phi1 - phi0), 20_001)
        p, _ = _np_groove(axis, rw, c, rs, 1.0, phis)
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        t = np.diff(p, axis=0) / seg[:, None]
        mid = 0.5 * (seg[1:] + seg[:-1])
        curvature = np.linalg.norm(np.diff(t, axis=0), axis=1) / mid
        assert curvature.max() <= kappa * (1 + 1e-3)
        for _ in range(5):
            i, j = np.sort(rng.integers(0, len(phis), size=2))
            length = seg[i:j].sum()
            bound = cylinder._length_bound(rw, phis[j] - phis[i], *p[i], *p[j], kappa)
            assert length <= bound * (1 + 1e-9) + 1e-15
        checked += 1
    assert checked > 50


# ---------------------------------------------------------------------------------------------
# the whole chain interpreted (the python mode above interprets only the called kernel)

_NOJIT_CASES = """
import math
import numpy as np
from packbed.kernels import cylinder as cyl

def values():
    rng = np.random.default_rng(61)
    out = [v for _ in range(3) for v in cyl.tube_entry_point(rng, 0.1, -0.2, 2.0, 0.3)]
    for k in range(20):
        u, v = np.linalg.qr(rng.normal(size=(3, 2)))[0].T
        rad = rng.uniform(0.85, 0.99)
        a = rng.uniform(0, 2 * math.pi)
        s = cyl.tube_arc_root(0.0, 0.0, 1.0, rad * math.cos(a), rad * math.sin(a), 0.1,
                              u[0], u[1], v[0], v[1], 0.0, 2 * math.pi, 1e-12, 0.0)
        out.append(s if s < np.inf else -1.0)
    for phi0 in (0.02, 0.03, 0.05):
        phi1, kind = cyl.groove_end(0.0, 0.0, 1.0, 0.95, 0.0, 0.5, 0.1, 1.0, phi0, 1.0)
        x, y, z, _ = cyl.groove_point(0.0, 0.0, 1.0, 0.95, 0.0, 0.5, 0.1, 1.0, 0.5 * (phi0 + phi1))
        phi, _ = cyl.groove_sphere_root(0.0, 0.0, 1.0, 0.95, 0.0, 0.5, 0.1, 1.0, x - 0.06, y,
                                        z - 0.08, 0.1, phi0, phi1, 1e-12, 0.0)
        out += [phi1, float(kind), phi if phi < np.inf else -1.0]
    return out
"""


def test_kernels_without_jit_agree():
    """The same cases with NUMBA_DISABLE_JIT=1 in a subprocess and compiled in this process."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(ROOT))
    script = _NOJIT_CASES + "\nimport json\nprint(json.dumps(values()))\n"
    res = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    namespace = {}
    exec(_NOJIT_CASES, namespace)
    compiled = namespace["values"]()
    assert sum(v > 0 for v in compiled[6:26]) > 3  # some arcs do reach the wall
    np.testing.assert_allclose(json.loads(res.stdout), compiled, rtol=0, atol=1e-12)
