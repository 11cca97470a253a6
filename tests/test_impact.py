"""The impact projection (kernels/impact.py), jitted and interpreted: hand-computed one-, two- and
three-contact cases, and random cases against Dykstra's alternating projections."""

import math

import numpy as np
import pytest

from packbed.kernels import impact
from packbed.kernels.geometry import MAX_CONTACTS

MODES = ["jit", "python"]


def _project(mode, normals, v):
    fn = impact.project_velocity
    if mode == "python":
        fn = getattr(fn, "py_func", fn)  # plain already under NUMBA_DISABLE_JIT
    n = np.zeros((MAX_CONTACTS, 3))
    normals = np.asarray(normals, dtype=float)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    n[: len(normals)] = normals
    wx, wy, wz, active = fn(n, len(normals), *v)
    return np.array([wx, wy, wz]), active


def _dykstra(normals, v, max_sweeps=100_000):
    """Projection of v onto the intersection of the half-spaces n_k . w >= 0 (Dykstra's
    alternating projections), swept until a hundred sweeps move it by less than 1e-14."""
    w = np.array(v, dtype=float)
    corrections = np.zeros((len(normals), 3))
    before = w.copy()
    for sweep in range(max_sweeps):
        for k, n in enumerate(normals):
            y = w + corrections[k]
            w_new = y - min(n @ y, 0.0) * n
            corrections[k] = y - w_new
            w = w_new
        if sweep % 100 == 99:
            if np.abs(w - before).max() < 1e-14:
                break
            before = w.copy()
    return w


@pytest.mark.parametrize("mode", MODES)
def test_one_contact_is_the_papers_rule(mode):
    """v' = v - n (v . n) for a closing contact; a separating one leaves v unchanged."""
    n = np.array([0.6, 0.0, 0.8])
    v = np.array([0.3, -0.2, -1.0])
    w, active = _project(mode, [n], v)
    assert w == pytest.approx(v - n * (v @ n), abs=1e-15)
    assert active == 1
    w, active = _project(mode, [n], -v)
    assert w == pytest.approx(-v, abs=0.0)
    assert active == 0


@pytest.mark.parametrize("mode", MODES)
def test_two_contacts_by_hand(mode):
    # A symmetric groove: both active, v' along the axis, impulses 1 / (2 cos a) each.
    a = 0.4
    n1, n2 = [math.sin(a), 0, math.cos(a)], [-math.sin(a), 0, math.cos(a)]
    w, active = _project(mode, [n1, n2], [0.0, 1.0, -1.0])
    assert w == pytest.approx([0.0, 1.0, 0.0], abs=1e-15)
    assert active == 0b11
    # Floor and a wall, moving away from the wall: only the floor acts.
    w, active = _project(mode, [[0, 0, 1], [1, 0, 0]], [1.0, 0.0, -1.0])
    assert w == pytest.approx([1.0, 0.0, 0.0], abs=0.0)
    assert active == 0b01
    # Floor and a wall, moving into both: the corner line.
    w, active = _project(mode, [[0, 0, 1], [1, 0, 0]], [-1.0, 0.5, -1.0])
    assert w == pytest.approx([0.0, 0.5, 0.0], abs=1e-15)
    assert active == 0b11
    # Where the sequential rule fails: removing the normal part for n1 = e_z first leaves
    # (1, 0, 0), which pushes into n2 = (-0.6, 0, 0.8). The projection acts through n2 alone:
    # w = v + 1.4 n2 = (0.16, 0, 0.12), and n1 . w = 0.12 >= 0.
    w, active = _project(mode, [[0, 0, 1], [-0.6, 0, 0.8]], [1.0, 0.0, -1.0])
    assert w == pytest.approx([0.16, 0.0, 0.12], abs=1e-15)
    assert active == 0b10


@pytest.mark.parametrize("mode", MODES)
def test_three_contacts_by_hand(mode):
    # A pocket of three tilted normals hit straight down: stopped dead.
    a = 0.7
    pocket = [[math.sin(a) * math.cos(p), math.sin(a) * math.sin(p), math.cos(a)]
              for p in (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)]
    w, active = _project(mode, pocket, [0.0, 0.0, -1.0])
    assert w == pytest.approx([0.0, 0.0, 0.0], abs=0.0)
    assert active == 0b111
    # A corner of three planes: into all three stops; leaving one keeps that component.
    corner = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    w, active = _project(mode, corner, [-1.0, -2.0, -3.0])
    assert w == pytest.approx([0.0, 0.0, 0.0], abs=0.0)
    assert active == 0b111
    w, active = _project(mode, corner, [-1.0, 2.0, -3.0])
    assert w == pytest.approx([0.0, 2.0, 0.0], abs=0.0)
    assert active == 0b101
    # The pocket hit from the side, v = (-1, 0, -0.1): into the sphere of normal 0 (tilted towards
    # +x), away from the other two: only normal 0 acts; checked by the optimality conditions.
    v = np.array([-1.0, 0.0, -0.1])
    w, active = _project(mode, pocket, v)
    n = np.array(pocket)
    assert np.all(n @ w >= -1e-15)
    impulses = np.linalg.lstsq(n[[k for k in range(3) if active >> k & 1]].T, w - v, rcond=None)
    assert np.all(impulses[0] >= 0.0)
    assert active == 0b001


@pytest.mark.parametrize("mode", MODES)
def test_random_projections_match_dykstra(mode):
    """Random normals (1 to 8 of them, in a half-space as contacts of one sphere are) and
    velocities: the result equals Dykstra's projection, is admissible, and satisfies the
    complementarity conditions on its active set."""
    rng = np.random.default_rng(8)
    stopped = 0
    for case in range(200 if mode == "jit" else 80):
        count = 1 + case % MAX_CONTACTS
        normals = rng.normal(size=(count, 3))
        normals[:, 2] = np.abs(normals[:, 2]) + 0.1 * (case % 3)
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        v = rng.normal(size=3)
        w, active = _project(mode, normals, v)
        reference = _dykstra(normals, v)
        assert w == pytest.approx(reference, abs=1e-7)
        assert np.all(normals @ w >= -1e-12)
        rates = normals @ w
        on = [k for k in range(count) if active >> k & 1]
        assert np.all(np.abs(rates[on]) <= 1e-12)
        if on:
            lam = np.linalg.lstsq(normals[on].T, w - v, rcond=None)[0]
            assert np.all(lam >= -1e-12)
            assert normals[on].T @ lam == pytest.approx(w - v, abs=1e-12)
        stopped += np.all(w == 0.0)
    assert stopped > 5
