"""Exact section kernels against closed forms, numerical integrals and the un-jitted code."""

import json
import os
import subprocess
import sys
from math import acos, pi, sqrt
from pathlib import Path

import numpy as np
import pytest

from packbed.kernels import sections as sec

ROOT = Path(__file__).resolve().parents[1]
MODES = ("jit", "py")


def kernel(fn, mode):
    """The compiled kernel, or its Python source run as plain Python (top level only)."""
    return fn if mode == "jit" else fn.py_func


def segment_area(rho, d):
    """Area of the part of a disc of radius rho beyond a chord at distance d from the centre."""
    return rho * rho * acos(d / rho) - d * sqrt(rho * rho - d * d)


def cap_volume(r, h):
    """Volume of a spherical cap of height h."""
    return pi * h * h * (3.0 * r - h) / 3.0


def chord_area(cu, cv, rho, u0, u1, v0, v1, n=400_000):
    """Midpoint-rule integral over u of the clipped chord length: an independent estimate."""
    lo, hi = max(u0, cu - rho), min(u1, cu + rho)
    if hi <= lo:
        return 0.0
    u = lo + (hi - lo) * (np.arange(n) + 0.5) / n
    h = np.sqrt(np.maximum(rho * rho - (u - cu) ** 2, 0.0))
    length = np.clip(np.minimum(v1, cv + h) - np.maximum(v0, cv - h), 0.0, None)
    return float(length.sum() * (hi - lo) / n)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(
    ("rect", "expected"),
    [
        ((-2.0, 2.0, -2.0, 2.0), pi),  # disc inside
        ((-0.5, 0.5, -0.3, 0.4), 0.7),  # rectangle inside the disc
        ((0.0, 2.0, -2.0, 2.0), pi / 2),  # edge through the centre
        ((0.0, 2.0, 0.0, 2.0), pi / 4),  # corner at the centre
        ((0.6, 2.0, -2.0, 2.0), segment_area(1.0, 0.6)),  # one edge cuts
        ((-0.6, 0.6, -2.0, 2.0), pi - 2 * segment_area(1.0, 0.6)),  # two parallel edges cut
        ((1.0, 2.0, -2.0, 2.0), 0.0),  # tangent from outside
        ((3.0, 4.0, 3.0, 4.0), 0.0),  # far away
    ],
)
def test_disc_rect_closed_forms(mode, rect, expected):
    area = kernel(sec.disc_rect_area, mode)(0.0, 0.0, 1.0, *rect)
    assert area == pytest.approx(expected, abs=1e-14)


@pytest.mark.parametrize("mode", MODES)
def test_disc_rect_corner_cut(mode):
    # region {u >= a, v >= b} of the unit disc, by direct integration of the chord
    a, b = 0.3, 0.5
    wa, wb = sqrt(1 - a * a), sqrt(1 - b * b)
    expected = 0.5 * (acos(b) - np.arcsin(a)) - 0.5 * (a * wa + b * wb) + a * b
    area = kernel(sec.disc_rect_area, mode)(0.0, 0.0, 1.0, a, 5.0, b, 5.0)
    assert area == pytest.approx(expected, abs=1e-14)


def test_disc_rect_random_against_chord_integral():
    rng = np.random.default_rng(11)
    for _ in range(40):
        cu, cv = rng.uniform(-1, 1, 2)
        rho = rng.uniform(0.1, 1.5)
        u0, u1 = np.sort(rng.uniform(-1.5, 1.5, 2))
        v0, v1 = np.sort(rng.uniform(-1.5, 1.5, 2))
        exact = sec.disc_rect_area(cu, cv, rho, u0, u1, v0, v1)
        assert exact == pytest.approx(chord_area(cu, cv, rho, u0, u1, v0, v1), abs=1e-8)


def test_disc_rect_tiles_add_up():
    # the disc's areas in a 5 x 4 tiling of a covering rectangle sum to pi rho^2
    us = np.array([-1.3, -0.7, 0.1, 0.35, 0.9, 1.6])
    vs = np.array([-1.2, -0.2, 0.25, 0.8, 1.4])
    total = sum(
        sec.disc_rect_area(0.1, 0.05, 1.1, us[i], us[i + 1], vs[j], vs[j + 1])
        for i in range(us.size - 1)
        for j in range(vs.size - 1)
    )
    assert total == pytest.approx(pi * 1.1**2, abs=1e-14)


@pytest.mark.parametrize("mode", MODES)
def test_sphere_plane_area_single(mode):
    fn = kernel(sec.sphere_plane_area, mode)
    for a in (-1.0, -0.4, 0.0, 0.7, 1.2):
        expected = pi * max(1.0 - a * a, 0.0)
        assert fn(0.0, 0.0, 0.0, 1.0, a, -3.0, 3.0, -3.0, 3.0) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(
    ("box", "expected"),
    [
        ((-2, 2, -2, 2, -2, 2), 4 * pi / 3),  # whole sphere
        ((0.5, 2, -2, 2, -2, 2), cap_volume(1.0, 0.5)),  # slab cuts a cap
        ((-0.2, 0.5, -2, 2, -2, 2), cap_volume(1, 1.2) - cap_volume(1, 0.5)),  # zone
        ((-2, 2, 0.4, 2, -2, 2), cap_volume(1.0, 0.6)),  # window edge cuts a cap
        ((-2, 2, 0, 2, -2, 2), 2 * pi / 3),  # window edge through the centre
        ((-2, 2, 0, 2, 0, 2), pi / 3),  # window corner at the centre
        ((0, 2, 0, 2, 0, 2), pi / 6),  # octant
        ((-0.3, 0.3, -0.3, 0.3, -0.3, 0.3), 0.216),  # box inside the sphere
        ((1.0, 2.0, -2, 2, -2, 2), 0.0),  # tangent slab
    ],
)
def test_sphere_box_closed_forms(mode, box, expected):
    a0, a1, u0, u1, v0, v1 = box
    vol = kernel(sec.sphere_box_volume, mode)(0.0, 0.0, 0.0, 1.0, a0, a1, u0, u1, v0, v1)
    assert vol == pytest.approx(expected, abs=1e-14)


def test_sphere_box_is_integral_of_plane_area():
    rng = np.random.default_rng(5)
    n = 200_000
    for _ in range(12):
        ca, cu, cv = rng.uniform(-0.5, 0.5, 3)
        r = rng.uniform(0.3, 1.0)
        a0, a1 = np.sort(rng.uniform(-1.5, 1.5, 2))
        u0, u1 = np.sort(rng.uniform(-1.2, 1.2, 2))
        v0, v1 = np.sort(rng.uniform(-1.2, 1.2, 2))
        xs = a0 + (a1 - a0) * (np.arange(n) + 0.5) / n
        areas = sec.plane_solid_areas(
            np.array([ca]), np.array([cu]), np.array([cv]), np.array([r]),
            np.array([0, 1]), np.array([r]), xs, u0, u1, v0, v1,
        )  # fmt: skip
        midpoint = areas.sum() * (a1 - a0) / n
        exact = sec.sphere_box_volume(ca, cu, cv, r, a0, a1, u0, u1, v0, v1)
        assert exact == pytest.approx(midpoint, abs=1e-9)


def test_sphere_box_additive_over_a_split():
    rng = np.random.default_rng(8)
    for _ in range(50):
        ca, cu, cv = rng.uniform(-0.5, 0.5, 3)
        a0, am, a1 = np.sort(rng.uniform(-1.2, 1.2, 3))
        u0, u1 = np.sort(rng.uniform(-1, 1, 2))
        v0, v1 = np.sort(rng.uniform(-1, 1, 2))
        whole = sec.sphere_box_volume(ca, cu, cv, 0.8, a0, a1, u0, u1, v0, v1)
        parts = sec.sphere_box_volume(ca, cu, cv, 0.8, a0, am, u0, u1, v0, v1) + (
            sec.sphere_box_volume(ca, cu, cv, 0.8, am, a1, u0, u1, v0, v1)
        )
        assert whole == pytest.approx(parts, abs=1e-14)


def grouped_spheres():
    """Two radius groups, each sorted along a: (a, u, v, r, group_start, group_rmax)."""
    rng = np.random.default_rng(3)
    big = np.sort(rng.uniform(0, 4, 7))
    small = np.sort(rng.uniform(0, 4, 30))
    a = np.concatenate([big, small])
    u = rng.uniform(0, 2, a.size)
    v = rng.uniform(0, 2, a.size)
    r = np.concatenate([rng.uniform(0.3, 0.5, big.size), rng.uniform(0.05, 0.1, small.size)])
    return a, u, v, r, np.array([0, big.size, a.size]), np.array([0.5, 0.1])


@pytest.mark.parametrize("mode", MODES)
def test_grouped_kernels_visit_every_cutting_sphere(mode):
    a, u, v, r, start, rmax = grouped_spheres()
    window = (0.2, 1.7, 0.3, 1.9)
    xs = np.linspace(0.0, 4.0, 57)
    planes = kernel(sec.plane_solid_areas, mode)(a, u, v, r, start, rmax, xs, *window)
    lows, highs = xs - 0.03, xs + 0.05
    slabs = kernel(sec.slab_solid_volumes, mode)(a, u, v, r, start, rmax, lows, highs, *window)
    for k, x in enumerate(xs):
        direct = sum(
            sec.sphere_plane_area(a[i], u[i], v[i], r[i], x, *window) for i in range(a.size)
        )
        assert planes[k] == pytest.approx(direct, abs=1e-15)
        direct = sum(
            sec.sphere_box_volume(a[i], u[i], v[i], r[i], lows[k], highs[k], *window)
            for i in range(a.size)
        )
        assert slabs[k] == pytest.approx(direct, abs=1e-15)


_NOJIT_CASES = """
import numpy as np
from packbed.kernels import sections as sec


def values():
    rng = np.random.default_rng(3)
    out = []
    for _ in range(6):
        ca, cu, cv = rng.uniform(-1, 1, 3)
        r = rng.uniform(0.3, 1.0)
        out.append(sec.disc_rect_area(cu, cv, r, -0.4, 0.7, -0.2, 0.9))
        out.append(sec.sphere_plane_area(ca, cu, cv, r, 0.1, -0.4, 0.7, -0.2, 0.9))
        out.append(sec.sphere_box_volume(ca, cu, cv, r, -0.3, 0.6, -0.4, 0.7, -0.2, 0.9))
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
    np.testing.assert_allclose(json.loads(res.stdout), namespace["values"](), rtol=0, atol=1e-14)
