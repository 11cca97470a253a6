"""Porosity profiles, bulk porosity and structure figures on synthetic beds with known answers."""

import json
import os
import subprocess
import sys
from math import pi, sqrt
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from packbed import profiles as pr
from packbed.kernels import sections as sec
from packbed.packing import Box

ROOT = Path(__file__).resolve().parents[1]


def _trapezoid(y, x):
    """Trapezoid rule (np.trapezoid exists only from numpy 2.0; pyproject promises 1.24)."""
    y, x = np.asarray(y), np.asarray(x)
    return float(np.sum((y[1:] + y[:-1]) * np.diff(x)) / 2.0)


def rejection_packing(radii, box, rng, *, low=None, high=None, others=None, max_tries=200_000):
    """Random non-overlapping spheres by simple rejection (random sequential addition).

    Centres are drawn uniformly in [low + r, high - r] (default: the box); ``others`` are
    (centers, radii) already placed that the new spheres must not overlap either.
    """
    box = np.asarray(box, dtype=float)
    low = np.zeros(3) if low is None else np.asarray(low, dtype=float)
    high = box if high is None else np.asarray(high, dtype=float)
    fixed_c, fixed_r = others if others is not None else (np.zeros((0, 3)), np.zeros(0))
    centers = np.empty((len(radii), 3))
    placed = 0
    for _ in range(max_tries):
        if placed == len(radii):
            break
        r = radii[placed]
        p = rng.uniform(low + r, high - r)
        all_c = np.vstack([fixed_c, centers[:placed]])
        all_r = np.concatenate([fixed_r, radii[:placed]])
        if np.all(np.sum((all_c - p) ** 2, axis=1) >= (all_r + r) ** 2):
            centers[placed] = p
            placed += 1
    assert placed == len(radii), "rejection packing did not fit"
    return centers


def cubic_lattice(d, counts):
    """Simple cubic lattice of touching spheres of diameter d filling a box from its corner."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in counts], indexing="ij"), -1).reshape(-1, 3)
    centers = (idx + 0.5) * d
    box = tuple(float(n * d) for n in counts)
    return centers, np.full(len(centers), d / 2), box


def hexagonal_wall_layer(d, periods_y, periods_z, margin=2):
    """Touching spheres on a triangular lattice against the wall x = 0, with a window of whole
    lattice periods (lattice shifted so no contact point lies on the window's edge).

    Returns centers, radii, box, window and the exact n_w = 2 / (sqrt(3) d^2).
    """
    row = sqrt(3.0) / 2.0 * d
    pts = []
    for j in range(-2 * margin, 2 * (periods_z + margin)):
        for i in range(-margin, periods_y + margin):
            y = (i + 0.25 + 0.5 * (j % 2)) * d
            z = (j + 0.25) * row
            pts.append((d / 2, y + margin * d, z + 2 * margin * row))
    centers = np.array(pts)
    box = (4.0 * d, (periods_y + 2 * margin) * d, 2 * (periods_z + 2 * margin) * row)
    window = pr.Window(
        y0=margin * d,
        y1=(margin + periods_y) * d,
        z0=2 * margin * row,
        z1=2 * (margin + periods_z) * row,
    )
    return centers, np.full(len(centers), d / 2), box, window, 2.0 / (sqrt(3.0) * d * d)


@pytest.fixture(scope="module")
def random_bed():
    """About 150 non-overlapping spheres of two sizes in the unit cube."""
    rng = np.random.default_rng(2024)
    radii = np.concatenate([np.full(110, 0.07), np.full(40, 0.03)])
    box = (1.0, 1.0, 1.0)
    return rejection_packing(radii, box, rng), radii, box


FULL = pr.Window()


def test_single_sphere_plane_and_slab():
    box = (1.0, 2.0, 3.0)
    c, r = np.array([[0.4, 1.0, 1.5]]), np.array([0.3])
    x = np.linspace(0.0, 1.0, 41)
    eps = pr.porosity_profile(c, r, box, x, window=FULL)
    expected = 1.0 - pi * np.maximum(0.09 - (x - 0.4) ** 2, 0.0) / 6.0
    np.testing.assert_allclose(eps, expected, rtol=0, atol=1e-15)
    # a slab holding the whole sphere
    slab = pr.porosity_profile(c, r, box, [0.4], window=FULL, kind="slab", bin_width=0.6)
    assert slab[0] == pytest.approx(1.0 - (4 / 3 * pi * 0.027) / (0.6 * 6.0), abs=1e-15)


def test_sphere_cut_by_window():
    box = (1.0, 2.0, 3.0)
    c, r = np.array([[0.5, 1.0, 1.5]]), np.array([0.3])
    # window edge y0 through the centre: half of each section, half of the sphere
    w = pr.Window(y0=1.0, y1=2.0)
    eps = pr.porosity_profile(c, r, box, [0.5, 0.65], window=w)
    np.testing.assert_allclose(eps, 1.0 - 0.5 * pi * (0.09 - np.array([0, 0.0225])) / 3.0)
    slab = pr.porosity_profile(c, r, box, [0.5], window=w, kind="slab", bin_width=1.0)
    assert slab[0] == pytest.approx(1.0 - 0.5 * 4 / 3 * pi * 0.027 / 3.0, abs=1e-15)
    # window edge z1 at 0.1 below the centre: the section keeps only a circular segment
    w = pr.Window(z1=1.4)
    rho = sqrt(0.09 - 0.01)
    seg = rho * rho * np.arccos(0.1 / rho) - 0.1 * sqrt(rho * rho - 0.01)
    eps = pr.porosity_profile(c, r, box, [0.6], window=w)
    assert eps[0] == pytest.approx(1.0 - seg / (2.0 * 1.4), abs=1e-15)


def test_hexagonal_wall_layer_closed_form():
    d = 0.1
    c, r, box, window, n_w = hexagonal_wall_layer(d, 4, 3)
    x = np.linspace(0.0, d, 51)
    eps = pr.porosity_profile(c, r, box, x, window=window)
    np.testing.assert_allclose(1.0 - eps, n_w * pi * x * (d - x), rtol=0, atol=1e-13)
    # the densest plane of a triangular layer: the disc packing fraction pi / (2 sqrt 3)
    mid = pr.porosity_profile(c, r, box, [d / 2], window=window)
    assert 1.0 - mid[0] == pytest.approx(pi / (2 * sqrt(3)), abs=1e-13)
    assert pr.wall_contact_density(c, r, box, window=window)["x0"] == pytest.approx(n_w)


def random_wall_layer(d, period, rng, count):
    """Non-overlapping spheres touching x = 0 at random (y, z), periodic with the given period,
    replicated so a window of one period sees every disc whole."""
    pts = []
    while len(pts) < count:
        p = rng.uniform(0.0, period, 2)
        ok = True
        for q in pts:
            delta = np.abs(p - q)
            delta = np.minimum(delta, period - delta)
            ok = ok and float(delta @ delta) >= d * d
        if ok:
            pts.append(p)
    yz = np.array(pts)
    shifts = [(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)]
    images = np.vstack([yz + period * (1.0 + np.array(s)) for s in shifts])
    centers = np.column_stack([np.full(len(images), d / 2), images])
    return centers, count / period**2


def test_near_wall_law_until_others_reach_in():
    d, period = 0.1, 0.5
    rng = np.random.default_rng(7)
    wall_c, n_w = random_wall_layer(d, period, rng, 12)
    box = (1.0, 3 * period, 3 * period)
    window = pr.Window(y0=period, y1=2 * period, z0=period, z1=2 * period)
    # a second population starting 0.7 d from the wall
    reach = 0.7 * d
    wall_r = np.full(len(wall_c), d / 2)
    inner_r = np.full(60, d / 2)
    inner_c = rejection_packing(
        inner_r, box, rng, low=(reach, 0, 0), high=box, others=(wall_c, wall_r)
    )
    c = np.vstack([wall_c, inner_c])
    r = np.concatenate([wall_r, inner_r])
    first = float(np.min(inner_c[:, 0] - inner_r))
    assert first >= reach
    x = np.linspace(0.0, first, 40)
    eps = pr.porosity_profile(c, r, box, x, window=window)
    np.testing.assert_allclose(1.0 - eps, n_w * pi * x * (d - x), rtol=0, atol=1e-13)
    assert eps[0] == 1.0
    h = 1e-7
    slope = (pr.porosity_profile(c, r, box, [h], window=window)[0] - 1.0) / h
    assert slope == pytest.approx(-pi * n_w * d, rel=1e-5)
    assert pr.wall_contact_density(c, r, box, window=window)["x0"] == pytest.approx(n_w)
    # beyond the reach of the second population the law no longer holds
    beyond = pr.porosity_profile(c, r, box, [first + 0.2 * d], window=window)[0]
    x_b = first + 0.2 * d
    assert 1.0 - beyond > n_w * pi * x_b * (d - x_b) + 1e-3


def voxel_solid_fraction(centers, radii, lo, hi, h):
    """Voxel grid (edge h) over the box [lo, hi]: True where the voxel centre is in a sphere."""
    n = np.round((np.asarray(hi) - np.asarray(lo)) / h).astype(int)
    axes = [lo[k] + h * (np.arange(n[k]) + 0.5) for k in range(3)]
    solid = np.zeros(n, dtype=bool)
    for c, r in zip(centers, radii, strict=True):
        sl = []
        for k in range(3):
            i0 = max(int(np.floor((c[k] - r - lo[k]) / h)), 0)
            i1 = min(int(np.ceil((c[k] + r - lo[k]) / h)) + 1, n[k])
            sl.append(slice(i0, i1))
        gx, gy, gz = np.meshgrid(*[axes[k][sl[k]] for k in range(3)], indexing="ij")
        solid[tuple(sl)] |= (gx - c[0]) ** 2 + (gy - c[1]) ** 2 + (gz - c[2]) ** 2 <= r * r
    return solid


def test_slab_profile_matches_voxels(random_bed):
    c, r, box = random_bed
    window = pr.Window(z0=0.1, z1=0.9)
    h, width = 1.0 / 200, 0.05
    solid = voxel_solid_fraction(c, r, (0.0, 0.0, 0.1), (1.0, 1.0, 0.9), h)
    per_bin = round(width / h)
    voxel_eps = 1.0 - solid.reshape(-1, per_bin, *solid.shape[1:]).mean(axis=(1, 2, 3))
    centres = (np.arange(voxel_eps.size) + 0.5) * width
    eps = pr.porosity_profile(c, r, box, centres, window=window, kind="slab", bin_width=width)
    # voxel error: each voxel cut by a sphere surface is misjudged by up to h^3 / 2 at random;
    # the surface of a sphere within a slab is 2 pi r times the overlap (Archimedes)
    overlap = np.clip(
        np.minimum(centres[:, None] + width / 2, c[:, 0] + r)
        - np.maximum(centres[:, None] - width / 2, c[:, 0] - r),
        0.0,
        None,
    )
    boundary = (2 * pi * r * overlap).sum(axis=1) / h**2
    sigma = np.sqrt(boundary / 12) * h**3 / (width * 1.0 * 0.8)
    assert np.all(sigma < 2e-4)
    assert np.all(np.abs(eps - voxel_eps) < 5 * sigma)


def test_plane_profile_matches_pixels(random_bed):
    c, r, box = random_bed
    window = pr.Window(z0=0.1, z1=0.9)
    h = 1.0 / 1000
    y = h * (np.arange(1000) + 0.5)
    z = 0.1 + h * (np.arange(800) + 0.5)
    gy, gz = np.meshgrid(y, z, indexing="ij")
    for x in (0.05, 0.13, 0.5, 0.77):
        solid = np.zeros(gy.shape, dtype=bool)
        for cc, rr in zip(c, r, strict=True):
            rho2 = rr * rr - (x - cc[0]) ** 2
            if rho2 > 0:
                solid |= (gy - cc[1]) ** 2 + (gz - cc[2]) ** 2 <= rho2
        exact = pr.porosity_profile(c, r, box, [x], window=window)[0]
        perimeter = 2 * pi * np.sqrt(np.maximum(r * r - (x - c[:, 0]) ** 2, 0.0)).sum()
        sigma = sqrt(perimeter / h / 12) * h * h / 0.8
        assert exact == pytest.approx(1.0 - solid.mean(), abs=5 * sigma + 1e-12)


def test_profile_integrates_to_window_fraction(random_bed):
    c, r, box = random_bed
    window = pr.Window(y0=0.05, y1=0.93, z0=0.12, z1=0.85)
    x = np.linspace(0.0, 1.0, 20_001)
    eps = pr.porosity_profile(c, r, box, x, window=window)
    bounds = window.bounds(box)
    fraction = pr.solid_volume(c, r, bounds) / np.prod(bounds[:, 1] - bounds[:, 0])
    assert _trapezoid(1.0 - eps, x) == pytest.approx(fraction, abs=1e-7)
    # and one slab spanning the box gives the same, exactly
    whole = pr.porosity_profile(c, r, box, [0.5], window=window, kind="slab", bin_width=1.0)
    assert 1.0 - whole[0] == pytest.approx(fraction, abs=1e-14)


def test_plane_and_slab_consistent(random_bed):
    c, r, box = random_bed
    window = pr.Window(z0=0.1, z1=0.9)
    centres = np.linspace(0.02, 0.98, 13)
    width = 0.04
    slab = pr.porosity_profile(c, r, box, centres, window=window, kind="slab", bin_width=width)
    for k, p in enumerate(centres):
        x = np.linspace(p - width / 2, p + width / 2, 4001)
        plane = pr.porosity_profile(c, r, box, x, window=window)
        assert slab[k] == pytest.approx(_trapezoid(plane, x) / width, abs=1e-7)
    thin = pr.porosity_profile(c, r, box, centres, window=window, kind="slab", bin_width=1e-6)
    plane = pr.porosity_profile(c, r, box, centres, window=window)
    np.testing.assert_allclose(thin, plane, rtol=0, atol=1e-6)


def test_slab_clipped_at_the_walls(random_bed):
    c, r, box = random_bed
    window = pr.Window(z0=0.1, z1=0.9)
    at_wall = pr.porosity_profile(c, r, box, [0.0], window=window, kind="slab", bin_width=0.1)
    inside = pr.porosity_profile(c, r, box, [0.025], window=window, kind="slab", bin_width=0.05)
    assert at_wall[0] == pytest.approx(inside[0], abs=1e-14)


def test_polydisperse_profile_is_sum_over_spheres(random_bed):
    c, r, box = random_bed
    window = pr.Window(y0=0.2, y1=0.7, z0=0.1, z1=0.9)
    x = np.linspace(0.0, 1.0, 23)
    eps = pr.porosity_profile(c, r, box, x, window=window)
    u0, u1, v0, v1 = window.transverse("x", box)
    for k, xk in enumerate(x):
        solid = sum(
            sec.sphere_plane_area(*ci, ri, xk, u0, u1, v0, v1) for ci, ri in zip(c, r, strict=True)
        )
        assert 1.0 - eps[k] == pytest.approx(solid / ((u1 - u0) * (v1 - v0)), abs=1e-14)


def test_other_axes_are_permutations(random_bed):
    c, r, box = random_bed
    lx, ly, lz = 1.0, 0.9, 1.0
    box = (lx, ly, lz)
    c = c * [1.0, 0.9, 1.0]
    r = r * 0.9
    pos = np.linspace(0.0, 0.9, 31)
    # along y with an (x, z) window == along x after swapping x and y
    w = pr.Window(x0=0.1, x1=0.8, z0=0.2, z1=0.9)
    along_y = pr.porosity_profile(c, r, box, pos, axis="y", window=w)
    swapped = pr.porosity_profile(
        c[:, [1, 0, 2]], r, (ly, lx, lz), pos, window=pr.Window(y0=0.1, y1=0.8, z0=0.2, z1=0.9)
    )
    np.testing.assert_allclose(along_y, swapped, rtol=0, atol=1e-15)
    # along z with an (x, y) window == along x after the cyclic permutation (z, x, y)
    w = pr.Window(x0=0.1, x1=0.8, y0=0.05, y1=0.85)
    along_z = pr.porosity_profile(c, r, box, pos, axis="z", window=w, kind="slab", bin_width=0.03)
    cyclic = pr.porosity_profile(
        c[:, [2, 0, 1]],
        r,
        (lz, lx, ly),
        pos,
        window=pr.Window(y0=0.1, y1=0.8, z0=0.05, z1=0.85),
        kind="slab",
        bin_width=0.03,
    )
    np.testing.assert_allclose(along_z, cyclic, rtol=0, atol=1e-15)


def test_default_window_rule():
    c, r, box = cubic_lattice(0.1, (8, 8, 12))
    w = pr.default_window(c, r, box)
    # three largest diameters from the side walls, the floor and the bed top max(z + r) = 1.2
    assert (w.x0, w.x1, w.y0, w.y1) == (pytest.approx(0.3), pytest.approx(0.5)) * 2
    assert (w.z0, w.z1) == (pytest.approx(0.3), pytest.approx(0.9))
    w2 = pr.default_window(c, r, box, n_diameters=1.0)
    assert (w2.x0, w2.x1, w2.y0, w2.y1) == (pytest.approx(0.1), pytest.approx(0.7)) * 2
    assert (w2.z0, w2.z1) == (pytest.approx(0.1), pytest.approx(1.1))
    with pytest.raises(ValueError, match=r"too small.*z range"):
        pr.default_window(c[c[:, 2] < 0.5], r[c[:, 2] < 0.5], box)


def test_window_bounds_and_validation():
    box = (1.0, 2.0, 3.0)
    b = pr.Window(y0=0.5, z1=2.0).bounds(box)
    np.testing.assert_array_equal(b, [[0, 1], [0.5, 2], [0, 2]])
    assert pr.Window(x0=0.1, x1=0.9, z0=1, z1=2).transverse("y", box) == (0.1, 0.9, 1.0, 2.0)
    assert pr.Window(y0=0.5).transverse("z", box) == (0.0, 1.0, 0.5, 2.0)
    with pytest.raises(ValueError, match="window y range"):
        pr.Window(y0=1.5, y1=2.5).bounds(box)
    with pytest.raises(ValueError, match="axis 'w' not in options"):
        pr.Window().transverse("w", box)


def test_profile_argument_errors(random_bed):
    c, r, box = random_bed
    with pytest.raises(ValueError, match="kind 'bin' not in options: plane, slab"):
        pr.porosity_profile(c, r, box, [0.5], window=FULL, kind="bin")
    with pytest.raises(ValueError, match="positive bin_width"):
        pr.porosity_profile(c, r, box, [0.5], window=FULL, kind="slab")
    with pytest.raises(ValueError, match="kind='slab' only"):
        pr.porosity_profile(c, r, box, [0.5], window=FULL, bin_width=0.1)
    with pytest.raises(ValueError, match="must lie in"):
        pr.porosity_profile(c, r, box, [1.5], window=FULL)
    with pytest.raises(ValueError, match="centers must have shape"):
        pr.porosity_profile(c[:, :2], r, box, [0.5], window=FULL)
    with pytest.raises(ValueError, match="box must be"):
        pr.porosity_profile(c, r, (1.0, -1.0, 1.0), [0.5], window=FULL)


def test_bulk_porosity_of_a_cubic_lattice():
    c, r, box = cubic_lattice(0.1, (10, 9, 14))
    # the core (3 diameters from walls, floor and top) spans whole lattice cells
    assert pr.bulk_porosity(c, r, box) == pytest.approx(1.0 - pi / 6, abs=1e-13)
    core = pr.bulk_porosity(c, r, box, window=pr.Window(x0=0.3, x1=0.5), margin=0.1)
    assert core == pytest.approx(1.0 - pi / 6, abs=1e-13)
    with pytest.raises(ValueError, match="no core left"):
        pr.bulk_porosity(c, r, box, margin=0.5)
    # the engine's Box is accepted wherever three lengths are
    engine_box = Box(*box)
    assert pr.bulk_porosity(c, r, engine_box) == pr.bulk_porosity(c, r, box)
    x = [0.25, 0.5]
    profile = pr.porosity_profile(c, r, box, x)
    assert np.array_equal(pr.porosity_profile(c, r, engine_box, x), profile)


def test_fold_averages_opposite_walls():
    x = np.linspace(0.0, 2.0, 11)
    values = np.vstack([x**2, np.cos(x)])
    f = pr.fold(x, values, 2.0, radii=[0.05, 0.1, 0.1])
    np.testing.assert_array_equal(f.distance, x[:6])
    np.testing.assert_allclose(f.values, 0.5 * (values[:, :6] + values[:, ::-1][:, :6]))
    np.testing.assert_allclose(f.distance_d, x[:6] / 0.2)
    assert pr.fold(x, x, 2.0, radii=[0.05, 0.1], fraction=1).diameter == 0.1
    np.testing.assert_array_equal(values[0], x**2)  # the unfolded input stays as it was
    even = pr.fold(np.array([0.0, 0.5, 1.5, 2.0]), np.array([1.0, 2.0, 4.0, 3.0]), 2.0)
    np.testing.assert_array_equal(even.values, [2.0, 3.0])
    with pytest.raises(ValueError, match="no diameter"):
        _ = even.distance_d
    with pytest.raises(ValueError, match="symmetric"):
        pr.fold(np.array([0.0, 0.3, 2.0]), np.zeros(3), 2.0)


def test_fold_of_a_mirrored_bed_is_its_half_profile(random_bed):
    c, r, box = random_bed
    mirrored = np.vstack([c, c * [-1, 1, 1] + [1, 0, 0]])
    x = np.linspace(0.0, 1.0, 101)
    window = pr.Window(z0=0.1, z1=0.9)
    eps = pr.porosity_profile(mirrored, np.concatenate([r, r]), box, x, window=window)
    original = pr.porosity_profile(c, r, box, x, window=window)
    folded = pr.fold(x, eps, 1.0).values
    np.testing.assert_allclose(folded, eps[:51], rtol=0, atol=1e-14)
    solid = (1.0 - original[:51]) + (1.0 - original[::-1][:51])
    np.testing.assert_allclose(folded, 1.0 - solid, rtol=0, atol=1e-14)


def brute_pairs(c, r, tol):
    gap = np.linalg.norm(c[:, None] - c[None], axis=-1) - r[:, None] - r[None]
    i, j = np.triu_indices(len(r), 1)
    keep = gap[i, j] <= tol
    return np.column_stack([i[keep], j[keep]])


def touching_cluster(rng, radii, box):
    """Spheres each placed tangent to a random earlier one (gap 0 up to rounding), no overlaps."""
    box = np.asarray(box)
    c = [box / 2]
    r = [radii[0]]
    for rad in radii[1:]:
        for _ in range(1000):
            k = rng.integers(len(c))
            n = rng.normal(size=3)
            p = c[k] + (r[k] + rad) * n / np.linalg.norm(n)
            if np.any(p < rad) or np.any(p > box - rad):
                continue
            gaps = np.linalg.norm(np.array(c) - p, axis=1) - np.array(r) - rad
            gaps[k] = np.inf
            if np.all(gaps >= 1e-6):
                c.append(p)
                r.append(rad)
                break
    return np.array(c), np.array(r)


def test_contact_pairs_against_brute_force():
    rng = np.random.default_rng(1)
    sizes = rng.choice([0.08, 0.05, 0.02, 0.006], size=400)
    c, r = touching_cluster(rng, sizes, (1.0, 1.0, 1.0))
    assert len(r) == sizes.size
    pairs = pr.contact_pairs(c, r)
    assert len(pairs) >= len(r) - 1
    np.testing.assert_array_equal(pairs, brute_pairs(c, r, 1e-9 * 0.16))
    loose = pr.contact_pairs(c, r, tol=0.01)
    np.testing.assert_array_equal(loose, brute_pairs(c, r, 0.01))


def test_a_thin_layer_gets_no_more_cells_than_its_limit_and_the_same_contacts():
    """A floor of spheres one layer deep, 100 x 100 contact reaches wide: the cells are
    coarsened in x and y only (scaled in three axes alike the layer kept 2.9 times its limit)."""
    extent = np.array([100.0, 100.0, 0.0])
    size = pr.cell_edge(extent, 1.0, 400.0)
    assert np.prod(np.maximum(extent / size, 1.0)) <= 400.0 * (1.0 + 1e-12)
    assert size == pytest.approx(5.0)
    rng = np.random.default_rng(3)
    c = np.column_stack((rng.uniform(0.0, 2.0, 300), rng.uniform(0.0, 2.0, 300),
                         np.full(300, 0.01)))
    r = np.full(300, 0.01)
    np.testing.assert_array_equal(pr.contact_pairs(c, r, tol=0.05), brute_pairs(c, r, 0.05))


def test_coordination_numbers_take_given_sphere_contacts():
    rng = np.random.default_rng(2)
    c, r = touching_cluster(rng, rng.choice([0.08, 0.05, 0.02, 0.006], size=300), (1.0,) * 3)
    pairs = pr.contact_pairs(c, r)
    given = np.bincount(pairs.ravel(), minlength=r.size)
    box = (1.0, 1.0, 1.0)
    found = pr.coordination_numbers(c, r, box)
    np.testing.assert_array_equal(found, pr.coordination_numbers(c, r, box, pairs=pairs))
    np.testing.assert_array_equal(found, pr.coordination_numbers(c, r, box, sphere_contacts=given))


def test_coordination_of_cubic_lattice():
    c, r, box = cubic_lattice(0.1, (8, 7, 13))
    counts = pr.coordination_numbers(c, r, box, walls=False)
    interior = np.all((c > 0.1) & (c < np.array(box) - 0.1), axis=1)
    assert np.all(counts[interior] == 6)
    assert len(pr.contact_pairs(c, r)) == (7 * 7 * 13 + 8 * 6 * 13 + 8 * 7 * 12)
    # every sphere has six contacts when walls and floor count (the top layer has five)
    with_walls = pr.coordination_numbers(c, r, box)
    assert np.all(with_walls[c[:, 2] < 1.2] == 6)
    assert pr.mean_coordination(c, r, box) == 6.0
    # the default window keeps clear of the walls; the whole box has wall spheres with five
    assert pr.mean_coordination(c, r, box, walls=False) == 6.0
    assert pr.mean_coordination(c, r, box, window=pr.Window(), walls=False) < 6.0
    density = pr.wall_contact_density(c, r, box)
    assert density == pytest.approx(dict.fromkeys(pr.SIDE_WALLS, 100.0))


def test_wall_contacts_masks():
    box = (1.0, 1.0, 1.0)
    c = np.array([[0.1, 0.5, 0.1], [0.9, 0.9, 0.5], [0.5, 0.5, 0.5]])
    m = pr.wall_contacts(c, np.full(3, 0.1), box)
    assert {k: v.tolist() for k, v in m.items()} == {
        "x0": [True, False, False],
        "x1": [False, True, False],
        "y0": [False, False, False],
        "y1": [False, True, False],
        "floor": [True, False, False],
    }


def test_status_fractions():
    status = np.array([0, 1, 1, 2, 2, 2, 2, 0], dtype=np.int8)
    assert pr.status_fractions(status) == {"bottom": 0.25, "stuck": 0.25, "rested": 0.5}
    with pytest.raises(ValueError, match="unknown status codes"):
        pr.status_fractions(np.array([0, 3]))


def test_packing_arrays_reads_engine_attributes():
    c, r, box = cubic_lattice(0.1, (2, 2, 2))
    packing = SimpleNamespace(
        centers=c, radii=r, spec=SimpleNamespace(box=SimpleNamespace(lx=0.2, ly=0.2, height=0.2))
    )
    centers, radii, dims = pr.packing_arrays(packing)
    assert centers is c
    assert radii is r
    assert dims == box


_NOJIT_CASE = """
import numpy as np
from packbed import profiles as pr


def values():
    rng = np.random.default_rng(4)
    c = rng.uniform(0.1, 0.9, (40, 3))
    r = rng.choice([0.08, 0.02], size=40)
    box = (1.0, 1.0, 1.0)
    w = pr.Window(y0=0.1, y1=0.8, z0=0.2, z1=0.9)
    x = np.linspace(0.0, 1.0, 9)
    plane = pr.porosity_profile(c, r, box, x, window=w)
    slab = pr.porosity_profile(c, r, box, x, axis="y", window=w, kind="slab", bin_width=0.1)
    pairs = pr.contact_pairs(c, r, tol=0.05)
    return {"plane": plane.tolist(), "slab": slab.tolist(), "pairs": pairs.tolist()}
"""


def test_profiles_and_contacts_without_jit_agree():
    """A small case with NUMBA_DISABLE_JIT=1 in a subprocess and compiled in this process."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(ROOT))
    script = _NOJIT_CASE + "\nimport json\nprint(json.dumps(values()))\n"
    res = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    plain = json.loads(res.stdout)
    namespace = {}
    exec(_NOJIT_CASE, namespace)
    jitted = namespace["values"]()
    np.testing.assert_allclose(plain["plane"], jitted["plane"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(plain["slab"], jitted["slab"], rtol=0, atol=1e-14)
    assert plain["pairs"] == jitted["pairs"]
    assert len(jitted["pairs"]) > 0


def test_a_given_axis_order_gives_the_same_profiles():
    """axis_order and subset_order are the sorts a profile does itself (ties included: spheres
    on the floor share z): the profiles and band volumes come out bit for bit the same."""
    rng = np.random.default_rng(4)
    c, r = touching_cluster(rng, rng.choice([0.08, 0.02, 0.006], size=300), (1.0,) * 3)
    c[::7, 2] = r[::7]  # ties in z
    order = pr.axis_order(c, "z")
    mask = r < 0.05
    np.testing.assert_array_equal(pr.subset_order(order, mask), pr.axis_order(c[mask], "z"))
    z = np.linspace(0.0, 1.0, 301)
    window = pr.Window(x0=0.1, x1=0.9, y0=0.1, y1=0.9)
    for sel, o in ((slice(None), order), (mask, pr.subset_order(order, mask))):
        assert np.array_equal(
            pr.porosity_profile(c[sel], r[sel], (1.0,) * 3, z, axis="z", window=window, order=o),
            pr.porosity_profile(c[sel], r[sel], (1.0,) * 3, z, axis="z", window=window))
        edges = np.linspace(0.0, 1.0, 6)
        rect = ((0.1, 0.9), (0.2, 0.8))
        assert np.array_equal(pr.band_solid_volumes(c[sel], r[sel], edges, rect, order=o),
                              pr.band_solid_volumes(c[sel], r[sel], edges, rect))
