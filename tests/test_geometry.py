"""Kernel-level tests of the analytic event geometry, jitted and interpreted (py_func)."""

import math

import numpy as np
import pytest

from packbed.kernels import geometry

MODES = ["jit", "python"]


def _kernel(fn, mode):
    return fn if mode == "jit" else fn.py_func


@pytest.mark.parametrize("mode", MODES)
def test_entering_root_matches_dense_sampling(mode):
    """The closed-form root is the first sign change from + to - found by brute-force sampling."""
    root = _kernel(geometry.entering_root, mode)
    rng = np.random.default_rng(5)
    s = np.linspace(0.0, 2.0 * math.pi, 200_001)
    checked = 0
    for _ in range(300):
        D, A, B = rng.normal(size=3)
        h = D + A * np.cos(s) + B * np.sin(s)
        if h[0] <= 1e-3:
            continue
        falling = np.flatnonzero((h[:-1] > 0) & (h[1:] <= 0))
        expected = s[falling[0]] if falling.size else np.inf
        got = root(D, A, B, 2.0 * math.pi, 1e-12, 0.0)
        if np.isfinite(expected):
            assert got == pytest.approx(expected, abs=1e-4)
            assert abs(D + A * math.cos(got) + B * math.sin(got)) < 1e-9
            checked += 1
        else:
            assert got == np.inf
    assert checked > 50


@pytest.mark.parametrize("mode", MODES)
def test_entering_root_contact_now_and_release_skip(mode):
    """A closing contact at s = 0 is an event at 0; a just-released (opening) one is not."""
    root = _kernel(geometry.entering_root, mode)
    # h(s) = cos s - 1 + (-1) sin s ... touching at 0 and closing: immediate event.
    assert root(-1.0, 1.0, -1.0, math.pi, 1e-12, 0.0) == 0.0
    # Touching at 0 and opening (B > 0): the next closing root is 2 atan2(B, A) = pi / 2.
    assert root(-1.0, 1.0, 1.0, math.pi, 1e-12, 1e-9) == pytest.approx(math.pi / 2)
    # Released, grazing (rounding-size closing rate): not an event at 0.
    assert root(-1.0, 1.0, -1e-14, math.pi, 1e-12, 1e-9) > 1.0
    # Released but clearly closing: an event at 0 all the same.
    assert root(-1.0, 1.0, -1e-3, math.pi, 1e-12, 1e-9) == 0.0
    # Beyond s_max: none.
    assert root(-1.0, 1.0, 1.0, 1.0, 1e-12, 1e-9) == np.inf


@pytest.mark.parametrize("mode", MODES)
def test_entering_root_of_a_grazing_path_curving_in(mode):
    """Touching at s = 0, leaving at a rate of 1e-7 of the curvature: the gap's next zero is
    2 atan2(B, A) = 1.86e-7 rad. The general formula (D^2 against A^2 + B^2, acos near 1) lost
    it, and a sphere in a binary bed passed into a released support (overlap 1.3 %)."""
    root = _kernel(geometry.entering_root, mode)
    a, b = 4.9999999999999474e-05, 4.652886038698073e-12
    d = -a - 8.3e-19
    s = root(d, a, b, 0.2245, 1e-16, 1e-9)
    assert s == pytest.approx(2 * math.atan2(b, a), rel=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_lowest_point_angle(mode):
    lowest = _kernel(geometry.lowest_point_angle, mode)
    # u up, v horizontal: lowest point half a turn away.
    assert lowest(1.0, 0.0) == pytest.approx(math.pi)
    # u horizontal, v down: a quarter turn.
    assert lowest(0.0, -1.0) == pytest.approx(math.pi / 2)


def _solve(normals, mode):
    n = np.zeros((geometry.MAX_CONTACTS, 3))
    normals = np.asarray(normals, dtype=float)
    n[: len(normals)] = normals / np.linalg.norm(normals, axis=1)[:, None]
    m, a0, a1, a2, f0, f1, f2, dx, dy, dz = _kernel(geometry.solve_supports, mode)(
        n, len(normals)
    )
    return m, np.array([a0, a1, a2]), np.array([f0, f1, f2]), np.array([dx, dy, dz])


@pytest.mark.parametrize("mode", MODES)
def test_support_problem_cases(mode):
    # No contact: free fall.
    m, _, _, delta = _solve(np.zeros((0, 3)), mode)
    assert m == geometry.FREE_FALL
    np.testing.assert_allclose(delta, [0, 0, -1])
    # One contact below the equator of the mover: it falls away from it.
    m, *_ = _solve([[0.3, 0.0, -0.5]], mode)
    assert m == geometry.FREE_FALL
    # One contact from above-side: rolls on it, tangentially, with force n_z.
    m, _active, forces, delta = _solve([[0.6, 0.0, 0.8]], mode)
    assert m == geometry.ONE_SUPPORT
    assert forces[0] == pytest.approx(0.8)
    assert abs(delta @ [0.6, 0.0, 0.8]) < 1e-15
    # Three symmetric supports below: a stable rest with equal positive forces.
    a = 2 * math.pi / 3
    normals = [[0.5 * math.cos(k * a), 0.5 * math.sin(k * a), math.sqrt(0.75)] for k in range(3)]
    m, _, forces, delta = _solve(normals, mode)
    assert m == geometry.REST
    np.testing.assert_allclose(forces, 1 / (3 * math.sqrt(0.75)))
    # Three supports all on one side: not a rest; the sphere rolls in a groove (or on one).
    normals = [[0.5, 0.1, 0.86], [0.5, -0.1, 0.86], [0.6, 0.0, 0.8]]
    m, _, forces, delta = _solve(normals, mode)
    assert m in (geometry.ONE_SUPPORT, geometry.TWO_SUPPORTS)
    assert delta[2] < 0
    for n in np.asarray(normals) / np.linalg.norm(normals, axis=1)[:, None]:
        assert n @ delta >= -1e-12


@pytest.mark.parametrize("mode", MODES)
def test_support_problem_wall_tie_is_not_a_rest(mode):
    """Centres in a wall plane: the wall carries no load, so the 'rest' is only marginal."""
    normals = [[1.0, 0.0, 0.0], [0.0, 0.6, 0.8], [0.0, -0.6, 0.8]]
    m, _, _forces, delta = _solve(normals, mode)
    assert m == geometry.TWO_SUPPORTS
    assert np.linalg.norm(delta) < geometry.DELTA_TOL


@pytest.mark.parametrize("mode", MODES)
def test_support_problem_near_coplanar_wedge(mode):
    """Three nearly coplanar normals with gravity inside their cone: a rest with large forces."""
    eps = 1e-6
    normals = [[1.0, 0.0, eps], [-0.5, 0.866, eps], [-0.5, -0.866, eps]]
    m, _, forces, _ = _solve(normals, mode)
    assert m == geometry.REST
    assert np.all(forces > 1e4)
    # Tilt two normals slightly down: the balance needs f = -1 / eps, so no rest.
    normals[0] = [1.0, 0.0, -eps]
    normals[1] = [-0.5, 0.866, -eps]
    m, *_ = _solve(normals, mode)
    assert m != geometry.REST
