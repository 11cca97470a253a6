"""The packing API: input validation, reproducibility, stopping rules, size and adhesion models."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from engine_helpers import make_packing

from packbed.check import check
from packbed.packing import (
    ON_BOTTOM,
    RESTED,
    STUCK,
    Box,
    ConstantAdhesion,
    DiscreteSizes,
    HamakerAdhesion,
    LogNormalSizes,
    PackingSpec,
    build_packing,
)


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: DiscreteSizes((-0.01,), (1.0,)), "sizes.radii[0]"),
        (lambda: DiscreteSizes((0.01, 0.02), (0.5, 0.4)), "that sum to 1 (they sum to 0.9)"),
        (lambda: DiscreteSizes((0.01, 0.02), (1.0,)), "one fraction per radius"),
        (lambda: DiscreteSizes((0.01, 0.01), (0.5, 0.5)), "distinct radii (0.01 is given more"),
        (lambda: ConstantAdhesion(K=1.5), "adhesion.K: 1.5"),
        (lambda: ConstantAdhesion(K_wall=-0.1), "adhesion.K_wall"),
        (lambda: ConstantAdhesion(K_wall=0.5), "would act exactly as 0"),
        (lambda: Box(lx=0.0), "box.lx"),
        (lambda: PackingSpec(sizes=DiscreteSizes((0.6,), (1.0,))), "must fit in the box"),
        (lambda: PackingSpec(max_spheres=0), "max_spheres"),
        (lambda: LogNormalSizes(0.01, 0.3, 0.02, 0.01), "sizes.lognormal.r_min"),
        (lambda: HamakerAdhesion(1e-20, 0.0, 2500.0, 1.0), "separation"),
        (lambda: ConstantAdhesion(classes=(-1,)), "adhesion.classes: [-1]"),
        (lambda: PackingSpec(sizes=DiscreteSizes((0.05, 0.01), (0.5, 0.5)),
                             adhesion=ConstantAdhesion(classes=(2,))), "0 to 1"),
        (lambda: PackingSpec(sizes=DiscreteSizes((0.05, 0.01, 0.02), (0.4, 0.3, 0.3)),
                             adhesion=ConstantAdhesion(classes=(0, 1))), "consecutive in size"),
        (lambda: PackingSpec(sizes=LogNormalSizes(0.01, 0.3, 0.005, 0.02),
                             adhesion=ConstantAdhesion(classes=(0,))), "needs discrete sizes"),
    ],
)
def test_bad_input_names_the_parameter(make, words):
    with pytest.raises(ValueError, match="not allowed") as info:
        make()
    assert words in str(info.value)


def test_same_seed_same_packing_and_chunking_does_not_matter():
    spec = PackingSpec(sizes=DiscreteSizes((0.04,), (1.0,)), adhesion=ConstantAdhesion(0.3))
    a = build_packing(spec, np.random.default_rng(9))
    b = build_packing(spec, np.random.default_rng(9), chunk=7)
    c = build_packing(spec, np.random.default_rng(10))
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.supports, b.supports)
    np.testing.assert_array_equal(a.status, b.status)
    assert a.n_spheres != c.n_spheres or not np.array_equal(a.centers, c.centers)


def test_stopping_rules():
    spec = PackingSpec(sizes=DiscreteSizes((0.03,), (1.0,)), max_spheres=500)
    packing = build_packing(spec, np.random.default_rng(1))
    assert packing.n_spheres == 500
    assert packing.stop_reason == "max_spheres"
    target = 0.05
    spec = PackingSpec(sizes=DiscreteSizes((0.03,), (1.0,)), max_solid_volume=target)
    packing = build_packing(spec, np.random.default_rng(1))
    assert packing.stop_reason == "max_solid_volume"
    volumes = 4 / 3 * np.pi * packing.radii**3
    assert volumes.sum() >= target > volumes[:-1].sum()
    # Bed height: nothing sticks out above it; filling stopped at the first sphere that would.
    packing = make_packing((0.03,), (1.0,), box=(0.5, 0.5, 0.3))
    assert packing.stop_reason == "bed_full"
    assert np.max(packing.centers[:, 2] + packing.radii) <= 0.3


def test_deposited_volume_fractions_match_the_request():
    """Spheres are drawn by number so that volume fractions match in expectation."""
    spec = PackingSpec(sizes=DiscreteSizes((0.02, 0.005), (0.7, 0.3)), max_spheres=20000)
    packing = build_packing(spec, np.random.default_rng(3))
    volumes = 4 / 3 * np.pi * packing.radii**3
    fines = volumes[packing.size_class == 1].sum() / volumes.sum()
    # About 2,700 coarse spheres: the relative error of their volume is near 1/sqrt(2700).
    assert fines == pytest.approx(0.3, abs=0.03)


def test_lognormal_sizes():
    sizes = LogNormalSizes(median_radius=0.01, sigma=0.25, r_min=0.004, r_max=0.025)
    spec = PackingSpec(sizes=sizes, box=Box(0.4, 0.4, 0.3))
    packing = build_packing(spec, np.random.default_rng(2))
    assert check(packing).ok
    r = packing.radii
    assert r.min() >= 0.004
    assert r.max() <= 0.025
    # Volume-weighted median radius close to the requested one.
    order = np.argsort(r)
    cumulative = np.cumsum(r[order] ** 3) / np.sum(r**3)
    assert r[order][np.searchsorted(cumulative, 0.5)] == pytest.approx(0.01, rel=0.05)


def test_hamaker_adhesion_makes_fines_stickier():
    # A 10 cm box: coarse spheres of 5 mm radius, fines of 0.5 mm.
    adhesion = HamakerAdhesion(
        hamaker_constant=1e-19, separation=4e-10, density=2650.0, length_scale=0.1
    )
    k_fine = adhesion.coefficient(0.005, 0.005)
    k_coarse = adhesion.coefficient(0.05, 0.05)
    assert 0 < k_coarse < k_fine <= 1
    assert adhesion.coefficient(0.05, None) == 0.0  # walls do not attract unless asked
    # Strong adhesion everywhere: ballistic deposition (every sphere sticks or lies on the floor).
    strong = HamakerAdhesion(
        hamaker_constant=1e-17, separation=4e-10, density=1000.0, length_scale=1e-6
    )
    assert strong.coefficient(0.05, 0.05) == 1.0
    packing = build_packing(
        PackingSpec(sizes=DiscreteSizes((0.05,), (1.0,)), adhesion=strong), np.random.default_rng(0)
    )
    assert np.all((packing.status == STUCK) | (packing.status == ON_BOTTOM))
    assert check(packing).ok


def test_constant_adhesion_between_chosen_classes_only():
    """K = 1 between the coarse spheres only: every stuck sphere is coarse and stuck to a coarse
    one; no fine sphere sticks. Listing every class is the same as every pair, packing for
    packing."""
    sizes = DiscreteSizes((0.05, 0.02), (0.8, 0.2))
    box = Box(0.5, 0.5, 0.4)

    def build(classes):
        spec = PackingSpec(sizes=sizes, box=box, adhesion=ConstantAdhesion(1.0, classes=classes))
        return build_packing(spec, np.random.default_rng(3))

    coarse = build((0,))
    stuck = coarse.status == STUCK
    assert np.count_nonzero(stuck) > 10
    assert np.all(coarse.size_class[stuck] == 0)
    assert np.all(coarse.size_class[coarse.supports[stuck, 0]] == 0)
    assert np.any((coarse.size_class == 1) & (coarse.status == RESTED))
    assert check(coarse).ok
    every, listed = build(None), build((1, 0))
    assert np.array_equal(every.centers, listed.centers)
    assert np.array_equal(every.status, listed.status)


def test_interpreted_kernels_give_the_same_packing():
    """NUMBA_DISABLE_JIT=1 runs the kernels as plain Python: the packing must be identical."""
    script = textwrap.dedent("""
        import numpy as np
        from packbed.packing import ConstantAdhesion, DiscreteSizes, PackingSpec, build_packing
        spec = PackingSpec(sizes=DiscreteSizes((0.08, 0.04), (0.5, 0.5)),
                           adhesion=ConstantAdhesion(0.2), max_spheres=150)
        p = build_packing(spec, np.random.default_rng(5))
        np.save(__import__("sys").argv[1], np.column_stack([p.centers, p.radii, p.status]))
    """)
    results = []
    for disable in ("0", "1"):
        path = f"{os.environ.get('TMPDIR', '/tmp')}/packbed_jit{disable}_{os.getpid()}.npy"
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable)
        subprocess.run([sys.executable, "-c", script, path], check=True, env=env, timeout=600)
        results.append(np.load(path))
        os.remove(path)
    np.testing.assert_array_equal(results[0], results[1])


def test_grid_layout_leaves_no_trace(monkeypatch):
    """The search grid is an accelerator only: another cell size gives the identical packing."""
    import packbed.packing as packing_module

    spec = PackingSpec(
        sizes=DiscreteSizes((0.05, 0.01), (0.6, 0.4)),
        box=Box(0.5, 0.5, 0.4),
        adhesion=ConstantAdhesion(0.2),
    )
    reference = build_packing(spec, np.random.default_rng(8))
    monkeypatch.setattr(packing_module, "_CELL_FACTOR", 3.3)
    coarse = build_packing(spec, np.random.default_rng(8))
    np.testing.assert_array_equal(reference.centers, coarse.centers)
    np.testing.assert_array_equal(reference.supports, coarse.supports)


def test_a_wide_lognormal_samples_from_the_upper_tail():
    """Outside try: sigma = 3 (mass median 0.02 in [0.001, 0.05]) was refused, its number
    distribution's CDF being 1 to rounding over the whole range; the survival function keeps the
    digits. Sampled radii stay in range and most are near r_min (the number median is far
    below it)."""
    sizes = LogNormalSizes(0.02, 3.0, 0.001, 0.05)
    cdf, log_r = sizes.inverse_cdf_table()
    assert cdf[0] == 0.0
    assert cdf[-1] == 1.0
    assert np.all(np.diff(cdf) >= 0.0)
    assert np.interp(0.5, cdf, np.exp(log_r)) < 0.002


def test_a_long_run_of_spheres_that_stick_out_returns_to_python_between_chunks():
    """A bed full long before max_overflows spheres in a row have stuck out keeps dropping
    spheres; each chunk still returns (progress is called, Ctrl-C can act) instead of looping
    inside the kernel. Run in a process of its own: without the rule it never returns."""
    script = textwrap.dedent("""\
        import numpy as np
        from packbed.packing import Box, DiscreteSizes, PackingSpec, build_packing

        class Enough(Exception):
            pass

        seen = []
        def progress(n, seconds):
            seen.append(n)
            if len(seen) >= 3 and seen[-1] == seen[-2] == seen[-3]:
                raise Enough
        spec = PackingSpec(sizes=DiscreteSizes((0.05,), (1.0,)), box=Box(0.3, 0.3, 0.2),
                           max_overflows=10**12)
        try:
            build_packing(spec, np.random.default_rng(0), progress=progress, chunk=500)
        except Enough:
            print("returned", seen[-1])
        """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=240, check=True, cwd=os.path.dirname(os.path.dirname(__file__)))
    assert out.stdout.startswith("returned ")
    assert int(out.stdout.split()[1]) > 5
