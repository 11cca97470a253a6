"""Radial profiles about a tube axis: kernels against mpmath and closed forms, invariants, sum
relations between the profiles, and Monte Carlo on a random bed in a tube."""

from math import pi, sqrt

import mpmath as mp
import numpy as np
import pytest

from packbed import radial
from packbed import stats as _stats
from packbed.kernels import radial as kr

mp.mp.dps = 30
NODES, WEIGHTS = kr._de_rule()


def reference_area(rho, s, zc, a, z0, z1, psi=(-pi, pi)):
    """The defining integral rho * integral |[zc - h, zc + h] & [z0, z1]| dpsi over the angles
    psi from the sphere's azimuth, by mpmath (30 digits), split where h reaches the window."""
    rho, s, zc, a, z0, z1 = map(mp.mpf, (rho, s, zc, a, z0, z1))
    p1, p2 = map(mp.mpf, psi)

    def length(psi):
        h2 = a * a - rho * rho - s * s + 2 * rho * s * mp.cos(psi)
        if h2 <= 0:
            return mp.mpf(0)
        h = mp.sqrt(h2)
        return max(mp.mpf(0), min(zc + h, z1) - max(zc - h, z0))

    cuts = {p1, p2}
    if p1 < 0 < p2:
        cuts.add(mp.mpf(0))
    for t in (mp.mpf(0), z0 - zc, z1 - zc):
        if abs(t) < a and rho * s > 0:
            cos_psi = (rho * rho + s * s - a * a + t * t) / (2 * rho * s)
            if -1 < cos_psi < 1:
                cuts.update(q for q in (mp.acos(cos_psi), -mp.acos(cos_psi)) if p1 < q < p2)
    return float(rho * mp.quad(length, sorted(cuts)))


def reference_lens(q, s, big_r):
    """Disc-disc intersection area by the textbook arccos formula, in mpmath."""
    if q <= 0 or s >= q + big_r:
        return mp.mpf(0)
    if s <= abs(big_r - q):
        return mp.pi * min(q, big_r) ** 2
    al = mp.acos((s * s + q * q - big_r * big_r) / (2 * s * q))
    be = mp.acos((s * s + big_r * big_r - q * q) / (2 * s * big_r))
    return q * q * (al - mp.sin(al) * mp.cos(al)) + big_r * big_r * (be - mp.sin(be) * mp.cos(be))


def reference_shell(r0, r1, s, zc, a, z0, z1):
    """Sphere volume in the shell and slab as the z-integral of lens areas (mpmath), split where
    the section circle touches a shell radius: independent of the kernel's rho-integral."""
    r0, r1, s, zc, a, z0, z1 = map(mp.mpf, (r0, r1, s, zc, a, z0, z1))
    lo, hi = max(z0, zc - a), min(z1, zc + a)
    if hi <= lo:
        return 0.0
    cuts = {lo, hi}
    for big_r in (r0, r1):
        for q in (abs(big_r - s), big_r + s):
            if q < a:
                for sign in (1, -1):
                    zq = zc + sign * mp.sqrt(a * a - q * q)
                    if lo < zq < hi:
                        cuts.add(zq)
    if lo < zc < hi:
        cuts.add(zc)

    def area(zz):
        q = mp.sqrt(max(a * a - (zz - zc) ** 2, 0))
        return reference_lens(q, s, r1) - reference_lens(q, s, r0)

    return float(mp.quad(area, sorted(cuts)))


def test_carlson_against_mpmath():
    rng = np.random.default_rng(5)
    for _ in range(100):
        x, y, z = rng.lognormal(0.0, 4.0, 3)
        if rng.random() < 0.3:
            x = 0.0
        assert kr.carlson_rf(x, y, z) == pytest.approx(float(mp.elliprf(x, y, z)), rel=2e-15)
        assert kr.carlson_rd(x, y, z) == pytest.approx(float(mp.elliprd(x, y, z)), rel=2e-15)


@pytest.mark.parametrize(("rho", "s", "zc", "z0", "z1", "expected"), [
    # sphere on the axis: a band of height 2 sqrt(1 - rho^2), clipped by the window
    (0.6, 0.0, 0.0, -5.0, 5.0, 2 * pi * 0.6 * 1.6),
    (0.6, 0.0, 0.3, 0.0, 5.0, 2 * pi * 0.6 * (0.8 + 0.3)),
    (0.6, 0.0, 0.3, 0.5, 0.7, 2 * pi * 0.6 * 0.2),
    # no cut: inside (rho < s - a), outside, tangent from inside and outside
    (0.3, 2.0, 0.0, -5.0, 5.0, 0.0),
    (3.5, 2.0, 0.0, -5.0, 5.0, 0.0),
    (1.0, 2.0, 0.0, -5.0, 5.0, 0.0),
    (3.0, 2.0, 0.0, -5.0, 5.0, 0.0),
    # rho + s = a: the circle touches the sphere's far side, h = sqrt(4 rho s) cos(psi / 2)
    (0.75, 0.25, 0.0, -5.0, 5.0, 16 * 0.75 * sqrt(0.75 * 0.25)),
    # window above the sphere
    (0.5, 0.5, 0.0, 1.0, 2.0, 0.0),
])
def test_cylinder_area_closed_forms(rho, s, zc, z0, z1, expected):
    area = kr.sphere_cylinder_area(rho, s, zc, 1.0, z0, z1)
    assert area == pytest.approx(expected, rel=1e-14, abs=1e-15)


def _hard_cases():
    """Hand cases near every non-analytic radius, plus random ones (a = 1)."""
    out = [
        (0.4, 0.3, 0.1, -5.0, 5.0), (0.4, 0.3, 0.1, -0.5, 0.2),  # contains the axis
        (0.7, 0.3, 0.0, -0.3, 0.9),  # rho + s = a, clipped
        (5.0, 5.0, 0.0, -5.0, 5.0), (1.0, 1.0, 0.2, 0.1, 0.3), (1e-6, 0.5, 0.0, -5.0, 5.0),
    ]
    for eps in (1e-12, 1e-8, 1e-4):
        for sign in (1.0, -1.0):
            out += [(0.7 + sign * eps, 0.3, 0.0, -0.3, 0.9),  # k close to 1
                    (1.3 - sign * eps, 0.3, 0.0, -5.0, 5.0),  # near tangent from outside
                    (1.5 + sign * eps, 2.5, 0.1, -0.2, 5.0),  # near tangent from inside
                    (0.3 + sqrt(1 - 0.36) + sign * eps, 0.3, 0.0, 0.6, 5.0)]  # h = t at psi = 0
    rng = np.random.default_rng(7)
    for _ in range(25):
        z0, z1 = np.sort(rng.uniform(-1.5, 1.5, 2))
        out.append((rng.uniform(0.01, 3.0), rng.uniform(0.0, 2.0), rng.uniform(-1, 1), z0, z1))
    return out


def test_cylinder_area_against_mpmath():
    for rho, s, zc, z0, z1 in _hard_cases():
        expected = reference_area(rho, s, zc, 1.0, z0, z1)
        area = kr.sphere_cylinder_area(rho, s, zc, 1.0, z0, z1)
        # 1e-12 of the area, or 1e-15 of a^2 for the vanishing areas near a tangency
        assert area == pytest.approx(expected, rel=1e-12, abs=1e-15), (rho, s, zc, z0, z1)


def test_cylinder_area_scales_as_length_squared():
    a = kr.sphere_cylinder_area(0.7, 0.4, 0.1, 1.0, -0.2, 0.5)
    b = kr.sphere_cylinder_area(0.7e-3, 0.4e-3, 0.1e-3, 1.0e-3, -0.2e-3, 0.5e-3)
    assert b == pytest.approx(a * 1e-6, rel=1e-14)


def test_lens_area_against_mpmath_near_tangency():
    for q, s, big_r in [(0.5, 0.0, 1.0), (2.0, 0.3, 1.0), (0.5, 0.5, 1.0), (0.5, 1.5 - 1e-9, 1.0),
                        (0.5, 0.5 + 1e-9, 1.0), (0.3, 1.0, 1.0), (1e-5, 1.0, 1.0)]:
        expected = float(reference_lens(*map(mp.mpf, (q, s, big_r))))
        assert kr.disc_lens_area(q, s, big_r) == pytest.approx(expected, rel=1e-13, abs=1e-17)


def test_shell_volume_against_lens_integral():
    cases = [(0.0, 5.0, 1.0, 0.0, -5.0, 5.0), (0.2, 0.9, 0.0, 0.0, -5.0, 5.0),
             (0.2, 0.9, 0.3, 0.1, -0.4, 0.5), (0.0, 0.7, 0.3, 0.0, -5.0, 5.0),
             (0.7, 1.3, 0.3, 0.0, -0.2, 5.0), (1.0, 1.2, 0.0, 0.0, -5.0, 5.0)]
    for eps in (1e-12, 1e-6):  # shell radii just short of and beyond a breakpoint (1 - s)
        cases += [(0.0, 0.7 - eps, 0.3, 0.1, -0.4, 0.5), (0.7 + eps, 2.0, 0.3, 0.1, -0.4, 0.5)]
    rng = np.random.default_rng(3)
    for _ in range(6):
        r0, r1 = np.sort(rng.uniform(0.0, 3.0, 2))
        z0, z1 = np.sort(rng.uniform(-1.5, 1.5, 2))
        cases.append((r0, r1, rng.uniform(0.0, 2.0), rng.uniform(-1.0, 1.0), z0, z1))
    for r0, r1, s, zc, z0, z1 in cases:
        with mp.workdps(20):
            expected = reference_shell(r0, r1, s, zc, 1.0, z0, z1)
        volume = kr.sphere_shell_volume(r0, r1, s, zc, 1.0, z0, z1, NODES, WEIGHTS)
        assert volume == pytest.approx(expected, rel=1e-12, abs=1e-14), (r0, r1, s, zc, z0, z1)


def random_tube_bed(seed, n_try=4000, tube_radius=1.0, height=1.5, radii=(0.1, 0.06)):
    """Non-overlapping spheres inside the tube by rejection (a simple independent generator),
    plus four spheres touching the wall at angles where the coordinates are exact."""
    rng = np.random.default_rng(seed)
    centers, rr = [], []
    for k, phi in enumerate((0.0, 0.5 * pi, pi, 1.5 * pi)):
        a = radii[0]
        s = tube_radius - a
        centers.append((s * round(np.cos(phi)), s * round(np.sin(phi)), 0.2 + 0.3 * k))
        rr.append(a)
    for _ in range(n_try):
        a = radii[rng.integers(len(radii))]
        s = (tube_radius - a) * sqrt(rng.random())
        phi = rng.uniform(0.0, 2 * pi)
        c = np.array([s * np.cos(phi), s * np.sin(phi), rng.uniform(a, height - a)])
        if centers:
            gap = np.linalg.norm(np.array(centers) - c, axis=1) - np.array(rr) - a
            if gap.min() < 0.0:
                continue
        centers.append(tuple(c))
        rr.append(a)
    return np.array(centers), np.array(rr)


@pytest.fixture(scope="module")
def bed():
    return random_tube_bed(1)


TUBE = {"axis": (0.0, 0.0), "tube_radius": 1.0}
Z = (0.3, 1.2)


def test_profile_is_one_at_the_wall_and_in_range(bed):
    c, r = bed
    s = np.hypot(c[:, 0], c[:, 1])
    assert np.max(s + r) == 1.0  # the four wall spheres touch it exactly
    rhos = np.linspace(0.0, 1.0, 801)
    eps = radial.surface_porosity(c, r, rhos, z=(0.0, 1.5), **TUBE)
    assert eps[-1] == 1.0
    assert np.all((eps >= 0.0) & (eps <= 1.0))
    assert eps.min() < 0.8  # the bed is not empty
    profile = radial.radial_profile(c, r, [0.0, 0.5, 1.0], z=Z, **TUBE)
    assert profile.porosity[0] == 1.0
    np.testing.assert_allclose(profile.distance_d, [0.0, 0.5, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(profile.rho, [1.0, 0.9, 0.8], rtol=0, atol=1e-15)


def test_kernel_pass_equals_the_sum_over_every_sphere(bed):
    """The candidate cut by s +- a drops no sphere: against a plain loop over all spheres."""
    c, r = bed
    rhos = np.linspace(0.0, 1.0, 41)[1:]
    s = np.hypot(c[:, 0], c[:, 1])
    total = np.array([sum(kr.sphere_cylinder_area(p, s[i], c[i, 2], r[i], *Z)
                          for i in range(r.size)) for p in rhos])
    eps = radial.surface_porosity(c, r, rhos, z=Z, **TUBE)
    np.testing.assert_allclose(1.0 - eps, total / (2 * pi * rhos * (Z[1] - Z[0])),
                               rtol=1e-13, atol=1e-15)


def test_surface_integrates_to_the_shell(bed):
    """integral of (solid fraction) 2 pi rho H d rho over a shell = its solid volume."""
    c, r = bed
    height = Z[1] - Z[0]
    for r0, r1 in [(0.0, 1.0), (0.25, 0.61), (0.8, 1.0)]:
        rho = np.linspace(r0, r1, 5001)
        solid = (1.0 - radial.surface_porosity(c, r, rho, z=Z, **TUBE)) * 2 * pi * rho * height
        integral = np.sum(0.5 * (solid[1:] + solid[:-1]) * np.diff(rho))
        eps = radial.shell_porosity(c, r, [r0, r1], z=Z, **TUBE)[0]
        assert integral == pytest.approx((1.0 - eps) * pi * (r1**2 - r0**2) * height, rel=1e-6)


def test_azimuthal_mean_is_the_surface_porosity(bed):
    c, r = bed
    phis = np.arange(2**16) * (2 * pi / 2**16)
    for rho in (0.3, 0.9):
        line = radial.azimuthal_porosity(c, r, phis, rho=rho, z=Z, **TUBE)
        assert np.all((line >= 0.0) & (line <= 1.0))
        surface = radial.surface_porosity(c, r, [rho], z=Z, **TUBE)[0]
        assert line.mean() == pytest.approx(surface, rel=1e-6)


def test_sector_area_against_mpmath():
    """The sector area (angles from the sphere's azimuth) against the defining integral."""
    rng = np.random.default_rng(4)
    cases = [(0.7, 0.3, 0.0, -3.0, 3.0, -0.3, 0.9), (0.5, 0.0, 0.1, -1.0, 2.0, -5.0, 5.0),
             (1.2, 0.3, 0.0, 2.5, 3.1, -5.0, 5.0), (1.9, 1.0, 0.0, 0.01, 0.5, -5.0, 5.0)]
    for _ in range(15):
        p1, p2 = np.sort(rng.uniform(-pi, pi, 2))
        z0, z1 = np.sort(rng.uniform(-1.5, 1.5, 2))
        cases.append((rng.uniform(0.01, 3.0), rng.uniform(0.0, 2.0), rng.uniform(-1, 1),
                      p1, p2, z0, z1))
    for rho, s, zc, p1, p2, z0, z1 in cases:
        expected = reference_area(rho, s, zc, 1.0, z0, z1, psi=(p1, p2))
        area = kr.sphere_sector_area(rho, s, zc, 1.0, p1, p2, z0, z1)
        assert area == pytest.approx(expected, rel=1e-12, abs=1e-15), (rho, s, zc, p1, p2)


def test_sectors_add_up_to_the_surface(bed):
    c, r = bed
    for rho in (0.2, 0.55, 0.95):
        surface = radial.surface_porosity(c, r, [rho], z=Z, **TUBE)[0]
        edges = np.linspace(-2.0, -2.0 + 2 * pi, 13)
        sectors = radial.sector_porosity(c, r, edges, rho=rho, z=Z, **TUBE)
        assert np.all((sectors >= 0.0) & (sectors <= 1.0))
        assert sectors.mean() == pytest.approx(surface, rel=1e-13)
        # one sector against the azimuthal profile averaged over it (midpoint rule)
        phis = edges[3] + (np.arange(20000) + 0.5) * (edges[4] - edges[3]) / 20000
        line = radial.azimuthal_porosity(c, r, phis, rho=rho, z=Z, **TUBE)
        assert line.mean() == pytest.approx(sectors[3], rel=1e-6)


def test_height_profile_integrates_to_the_shell(bed):
    c, r = bed
    zs = np.linspace(Z[0], Z[1], 5001)
    for rho in [(0.0, 1.0), (0.2, 0.7)]:
        eps = radial.height_porosity(c, r, zs, rho=rho, **TUBE)
        assert np.all((eps >= 0.0) & (eps <= 1.0))
        integral = np.sum(0.5 * ((1 - eps[1:]) + (1 - eps[:-1])) * np.diff(zs))
        shell = radial.shell_porosity(c, r, list(rho), z=Z, **TUBE)[0]
        assert integral / (Z[1] - Z[0]) == pytest.approx(1.0 - shell, rel=1e-6)
    np.testing.assert_array_equal(radial.height_porosity(c, r, zs[:50], **TUBE),
                                  radial.height_porosity(c, r, zs[:50], rho=(0.0, 1.0), **TUBE))


def test_surface_at_the_axis_is_the_limit(bed):
    c, r = bed
    eps = radial.surface_porosity(c, r, [0.0, 1e-9], z=Z, **TUBE)
    assert eps[0] == pytest.approx(eps[1], abs=1e-7)


def _solid_fraction(points, c, r):
    """Fraction of the points inside some sphere (points sorted by z once, sliced per sphere)."""
    pts = points[np.argsort(points[:, 2])]
    inside = np.zeros(len(pts), dtype=bool)
    for ci, ri in zip(c, r, strict=True):
        i0, i1 = np.searchsorted(pts[:, 2], [ci[2] - ri, ci[2] + ri])
        inside[i0:i1] |= np.sum((pts[i0:i1] - ci) ** 2, axis=1) < ri * ri
    return inside.mean()


def test_monte_carlo_shell_and_surface(bed):
    c, r = bed
    rng = np.random.default_rng(9)
    n = 200_000
    for r0, r1 in [(0.0, 0.5), (0.85, 1.0)]:
        rho = np.sqrt(rng.uniform(r0 * r0, r1 * r1, n))
        phi = rng.uniform(0, 2 * pi, n)
        pts = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(*Z, n)])
        f = _solid_fraction(pts, c, r)
        exact = 1.0 - radial.shell_porosity(c, r, [r0, r1], z=Z, **TUBE)[0]
        assert abs(f - exact) < 5 * sqrt(exact * (1 - exact) / n)
    for rho in (0.45, 0.93):
        phi = rng.uniform(0, 2 * pi, n)
        pts = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(*Z, n)])
        f = _solid_fraction(pts, c, r)
        exact = 1.0 - radial.surface_porosity(c, r, [rho], z=Z, **TUBE)[0]
        assert abs(f - exact) < 5 * sqrt(exact * (1 - exact) / n)


def test_shell_profile_kind(bed):
    c, r = bed
    d = 0.2
    prof = radial.radial_profile(c, r, [0.0, 1.0, 5.0], z=Z, kind="shell", bin_width_d=0.5, **TUBE)
    expected = [radial.shell_porosity(c, r, [1.0 - 0.05, 1.0], z=Z, **TUBE)[0],
                radial.shell_porosity(c, r, [1.0 - d - 0.05, 1.0 - d + 0.05], z=Z, **TUBE)[0],
                radial.shell_porosity(c, r, [0.0, 0.05], z=Z, **TUBE)[0]]
    np.testing.assert_allclose(prof.porosity, expected, rtol=0, atol=1e-15)


def test_ensemble_mean_and_se():
    beds = {7: random_tube_bed(2, n_try=600), 3: random_tube_bed(3, n_try=600)}
    dist = np.linspace(0.0, 2.0, 9)
    summary = radial.radial_ensemble(beds, dist, z=Z, **TUBE)
    rows = [radial.radial_profile(*beds[k], dist, z=Z, **TUBE).porosity for k in (3, 7)]
    expected = _stats.summarize(np.array(rows))
    np.testing.assert_array_equal(summary.mean, expected.mean)
    np.testing.assert_array_equal(summary.sem, expected.sem)
    assert summary.mean[0] == 1.0
    assert summary.sem[0] == 0.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"axis": (0.0,)}, "axis must be two finite numbers"),
    ({"tube_radius": -1.0}, "tube_radius must be finite and positive"),
    ({"z": (1.0, 0.5)}, "z must be two finite numbers"),
    ({"rhos": [0.5, 1.5]}, r"rhos must lie in \[0, tube_radius = 1.0\]"),
])
def test_surface_porosity_rejects_bad_input(kwargs, message):
    args = {"axis": (0.0, 0.0), "tube_radius": 1.0, "z": (0.0, 1.0), "rhos": [0.5]}
    args.update(kwargs)
    c, r = np.zeros((1, 3)), np.ones(1) * 0.1
    with pytest.raises(ValueError, match=message):
        radial.surface_porosity(c, r, args.pop("rhos"), **args)


def test_profile_rejects_bad_kind_and_bins():
    c, r = np.zeros((1, 3)), np.ones(1) * 0.1
    with pytest.raises(ValueError, match="kind 'voxel' not in options: surface, shell"):
        radial.radial_profile(c, r, [0.0], z=(0, 1), kind="voxel", **TUBE)
    with pytest.raises(ValueError, match="needs a finite positive bin_width_d"):
        radial.radial_profile(c, r, [0.0], z=(0, 1), kind="shell", **TUBE)
    with pytest.raises(ValueError, match="bin_width_d is for kind='shell' only"):
        radial.radial_profile(c, r, [0.0], z=(0, 1), bin_width_d=0.1, **TUBE)
    with pytest.raises(ValueError, match="tube_radius - distances_d"):
        radial.radial_profile(c, r, [6.0], z=(0, 1), **TUBE)
    with pytest.raises(ValueError, match="rho must be one radius"):
        radial.azimuthal_porosity(c, r, [0.0], rho=[0.5, 0.6], z=(0, 1), **TUBE)
    with pytest.raises(ValueError, match=r"rho must be two finite numbers \(lo, hi\)"):
        radial.height_porosity(c, r, [0.0], rho=(0.5, 0.2), **TUBE)
    with pytest.raises(ValueError, match="spanning at most 2 pi"):
        radial.sector_porosity(c, r, [0.0, 7.0], rho=0.5, z=(0, 1), **TUBE)
    with pytest.raises(ValueError, match="rho must be positive for sectors"):
        radial.sector_porosity(c, r, [0.0, 1.0], rho=0.0, z=(0, 1), **TUBE)
    with pytest.raises(ValueError, match="strictly ascending"):
        radial.shell_porosity(c, r, [0.5, 0.5], z=(0, 1), **TUBE)
