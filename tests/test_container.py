"""The container interface: the Python table and geometry of the box, the kernels' wall functions,
and no wall id or status literal outside the two container modules."""

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from packbed.container import BOX_WALLS, NO_SUPPORT
from packbed.kernels import container as kc
from packbed.packing import (
    STATUS_NAMES,
    Box,
    ConstantAdhesion,
    DiscreteSizes,
    PackingSpec,
    build_packing,
)

PACKAGE = Path(__file__).resolve().parents[1] / "packbed"
# Only these modules may spell out wall ids, wall names or how ids are made.
CONTAINER_MODULES = {PACKAGE / "container.py", PACKAGE / "kernels" / "container.py"}
# The one definition of the status names (the codes are the kernels': deposition.py).
STATUS_DEFINITION = (PACKAGE / "packing.py", "STATUS_NAMES = {")
# Literals that stand for a wall id, a wall name or a status code; (pattern, what it is).
FORBIDDEN = [
    (re.compile(r"-[2-5]\s*[xy]\s*="), "a wall id listed with its plane (-2 x=0)"),
    (re.compile(r"[!=]=\s*-[2-5]\b"), "a comparison with a wall id"),
    (re.compile(r"\bWALL_ID_BASE\b"), "the wall id rule outside the container"),
    (re.compile(r"[\"'](x0|x1|y0|y1)[\"']"), "a wall name"),
    (re.compile(r"status\w*(\[[^]]*\])?\s*[!=]=\s*-?\d"), "a status code"),
    (re.compile(r"[\"'](bottom|stuck|rested)[\"']"), "a status name"),
]


def _sources():
    return sorted(p for p in PACKAGE.rglob("*.py") if p not in CONTAINER_MODULES)


@pytest.mark.parametrize(("line", "caught"), [
    ('"walls -2 x=0, -3 x=lx"', True),
    ("if supports[i, 0] == -3:", True),
    ("w = WALL_ID_BASE - s", True),
    ('touching["x1"]', True),
    ("bad = status[i] == 2", True),
    ("counts['stuck']", True),
    ("exp(-3 sigma^2)", False),
    ('f"{LENGTH_UNIT}-2"', False),
    ("status == RESTED", False),
])
def test_the_literal_patterns_catch_what_they_should(line, caught):
    assert any(p.search(line) for p, _ in FORBIDDEN) == caught


def test_no_wall_id_or_status_literal_outside_the_container_modules():
    found = []
    for path in _sources():
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if (path, line[:len(STATUS_DEFINITION[1])]) == STATUS_DEFINITION:
                continue
            for pattern, what in FORBIDDEN:
                if pattern.search(line):
                    found.append(f"{path.relative_to(PACKAGE)}:{number}: {what}: {line.strip()}")
    assert not found, "\n".join(found)
    # the status names have one definition, which every status code has
    assert set(STATUS_NAMES) == {0, 1, 2}


def test_wall_table_matches_the_kernels():
    assert len(BOX_WALLS) == kc.N_WALLS
    assert [w.contact_id for w in BOX_WALLS] == [kc.wall_id(w) for w in range(kc.N_WALLS)]
    assert [kc.wall_index(w.contact_id) for w in BOX_WALLS] == list(range(kc.N_WALLS))
    assert len({w.name for w in BOX_WALLS}) == kc.N_WALLS
    assert all(w.contact_id < NO_SUPPORT for w in BOX_WALLS)  # apart from sphere indices >= 0
    box = Box(0.5, 0.25, 1.0)
    assert box.wall("x1") is box.wall(BOX_WALLS[1].contact_id) is BOX_WALLS[1]
    with pytest.raises(ValueError, match=r"no wall 'z0'.*options: x0 \(-2\), x1 \(-3\)"):
        box.wall("z0")
    assert box.supports_description() == (
        "sphere indices >= 0, walls -2 x = 0, -3 x = lx, -4 y = 0, -5 y = ly, -1 unused")


def test_box_geometry():
    box = Box(0.5, 0.25, 2.0)
    assert box.cross_section_area == 0.125
    assert box.volume == 0.25
    assert box.profile_axis == "x"
    assert box.profile_walls == (0.0, 0.5)
    assert box.entry_bounds(0.05) == ((0.05, 0.45), (0.05, 0.2))
    dims, _, _ = box.kernel_arrays()
    assert dims.tolist() == [0.5, 0.25, 2.0]
    c = np.array([[0.1, 0.1, 0.1], [0.44, 0.19, 1.9], [0.02, 0.1, 0.5], [0.2, 0.1, 1.99]])
    r = np.array([0.05, 0.05, 0.05, 0.05])
    gaps = box.wall_gaps(c, r)
    assert list(gaps) == [w.name for w in BOX_WALLS]
    np.testing.assert_allclose(gaps["x0"], [0.05, 0.39, -0.03, 0.15])
    np.testing.assert_allclose(gaps["y1"], [0.1, 0.01, 0.1, 0.1])
    assert box.contains(c, r).tolist() == [True, True, False, False]
    assert box.contains(c, r, tol=0.9).tolist() == [True, True, True, True]


def _arc(rng):
    """A random arc: Q, rho and an orthonormal (u, v)."""
    q = rng.uniform(0.2, 0.8, 3)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    v = rng.normal(size=3)
    v -= (v @ u) * u
    v /= np.linalg.norm(v)
    return q, rng.uniform(0.05, 0.5), u, v


def test_wall_arc_root_is_the_first_entry_found_by_sampling():
    normals, offsets = kc.box_walls(1.0, 1.0)
    rng = np.random.default_rng(3)
    s = np.linspace(0.0, 2.0 * math.pi, 100_001)
    r, entered = 0.05, 0
    for _ in range(200):
        q, rho, u, v = _arc(rng)
        path = q + rho * (np.cos(s)[:, None] * u + np.sin(s)[:, None] * v)
        for w in range(kc.N_WALLS):
            gap = path @ normals[w] - offsets[w] - r
            if gap[0] <= 1e-3:
                continue
            falling = np.flatnonzero((gap[:-1] > 0) & (gap[1:] <= 0))
            got = kc.wall_arc_root(normals, offsets, w, *q, rho, *u, *v, r, 2.0 * math.pi,
                                   1e-12 * r, 0.0)
            if falling.size:
                assert got == pytest.approx(s[falling[0]], abs=1e-4)
                entered += 1
            else:
                assert got == np.inf
    assert entered > 50


def test_wall_normal_is_the_gap_gradient():
    normals, offsets = kc.box_walls(0.7, 0.4)
    p = np.array([0.3, 0.2, 0.5])
    for w in range(kc.N_WALLS):
        n = np.array(kc.wall_normal(normals, offsets, w, *p))
        grad = [(kc.wall_gap(normals, offsets, w, *(p + 1e-6 * e), 0.05)
                 - kc.wall_gap(normals, offsets, w, *(p - 1e-6 * e), 0.05)) / 2e-6
                for e in np.eye(3)]
        np.testing.assert_allclose(grad, n, atol=1e-9)


def test_wall_parallel_snaps_only_a_touching_arc_within_rounding():
    normals, offsets = kc.box_walls(1.0, 1.0)
    r = 0.05
    u = np.array([0.0, 1e-13, 1.0])
    u /= np.linalg.norm(u)
    v = np.array([1e-8, 1.0, 0.0])
    v -= (v @ u) * u
    v /= np.linalg.norm(v)
    touching = (r, 0.5, 0.5)  # on the wall x = 0 (wall 0)
    got = kc.wall_parallel(normals, offsets, 0, *touching, r, *u, *v)
    assert got[0] == 0.0
    assert got[3] == 0.0
    assert np.linalg.norm(got[:3]) == pytest.approx(1.0)
    assert abs(np.dot(got[:3], got[3:])) < 1e-15
    away = (0.3, 0.5, 0.5)
    assert kc.wall_parallel(normals, offsets, 0, *away, r, *u, *v) == (*u, *v)
    tilted = np.array([0.01, 0.0, 1.0]) / math.hypot(0.01, 1.0)
    assert kc.wall_parallel(normals, offsets, 0, *touching, r, *tilted, *v)[:3] == tuple(tilted)


def test_wall_reenters_only_an_arc_that_curves_back_into_a_wall_it_touches():
    normals, offsets = kc.box_walls(1.0, 1.0)
    r, rho = 0.05, 0.1
    # The arc's centre Q beyond the wall's contact plane: s = 0 touches x = 0 and curves in.
    q = (r - rho, 0.5, 0.5)
    u = (1.0, 0.0, 0.0)
    assert kc.wall_reenters(normals, offsets, 0, *q, rho, *u, 0.0, 1.0, 0.0, r, 1e-9)
    # leaving the wall at a clear rate: the gap's next zero is 0.2 rad away
    tilt = (math.sin(0.1), math.cos(0.1), 0.0)
    assert not kc.wall_reenters(normals, offsets, 0, *q, rho, *u, *tilt, r, 1e-9)
    assert kc.wall_reenters(normals, offsets, 0, *q, rho, *u, *tilt, r, 0.3)
    # not touching
    assert not kc.wall_reenters(normals, offsets, 0, r - rho + 0.01, 0.5, 0.5, rho, *u, 0.0,
                                1.0, 0.0, r, 1e-9)


def test_check_finds_a_sphere_through_a_wall_by_the_wall_functions():
    from packbed.check import check

    spec = PackingSpec(sizes=DiscreteSizes((0.1,), (1.0,)), box=Box(0.6, 0.6, 0.6),
                       adhesion=ConstantAdhesion(0.0))
    packing = build_packing(spec, np.random.default_rng(1))
    assert check(packing).ok
    assert packing.spec.box.contains(packing.centers, packing.radii, tol=1e-9).all()
    moved = packing.centers.copy()
    moved[0, 1] = 0.6 - 0.09  # through the wall y = ly by 0.01
    bad = dataclasses.replace(packing, centers=moved)
    assert any("outside the container (first: 0)" in p for p in check(bad).problems)
    assert not bad.spec.box.contains(bad.centers, bad.radii)[0]
