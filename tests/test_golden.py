"""Golden packings: a few (spec, seed) pairs whose packing and profile are fixed bit for bit.

A change that moves any sphere of these beds by one rounding step, or any profile value, fails
here; such a change must say so in CHANGELOG.md and update the hashes deliberately. The hashes
were taken with packbed 0.3.0.dev0 on an AMD EPYC (Zen 3) with numba 0.68.1, and are the same
when the kernels are compiled for the generic x86-64 target (the last test): the packings do not
depend on the CPU the kernels were compiled for.
"""

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from packbed.packing import (
    Box,
    ConstantAdhesion,
    DiscreteSizes,
    HamakerAdhesion,
    LogNormalSizes,
    PackingSpec,
    build_packing,
)
from packbed.profiles import Window, porosity_profile

# name: (spec, seed, spheres, hash of the packing, hash of its x profile)
GOLDEN = {
    "mono-r0.05-K0": (PackingSpec(), 3, 823, "4764089578b85d56", "33c295c9887e2626"),
    "mono-r0.02-K0.3": (
        PackingSpec(sizes=DiscreteSizes((0.02,), (1.0,)), adhesion=ConstantAdhesion(0.3)),
        11, 12587, "4f87a6ddd5e79e7f", "6bd1fd11d2222457"),
    "binary-fig4-K0": (
        PackingSpec(sizes=DiscreteSizes((0.05, 0.005), (0.76, 0.24)), max_spheres=20000),
        3, 20000, "2dc023dcda2af394", "b2f9e0203f557e5f"),
    "lognormal-s0.5": (PackingSpec(sizes=LogNormalSizes(0.02, 0.5, 0.01, 0.05)),
                       5, 25318, "e41de19f13bd1754", "f4ed08f72257a499"),
    "hamaker-wall": (
        PackingSpec(sizes=DiscreteSizes((0.05, 0.025), (0.5, 0.5)),
                    adhesion=HamakerAdhesion(1e-19, 4e-10, 2650.0, 2e-5, wall=True)),
        7, 1015, "00d7b62a10716812", "1b8e13b95f7b6ce4"),
    "monolayer": (PackingSpec(box=Box(1.0, 1.0, 0.1), max_overflows=300),
                  2, 74, "abbfb0496ce23161", "7fda805c7e5ef9d9"),
    "column-1.5d": (PackingSpec(box=Box(0.15, 0.15, 1.0)), 4, 13, "da617bc1c4504c7b",
                    "03d5a9cd3cb8e575"),
}


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def golden_hashes(names) -> dict[str, list]:
    """[spheres, packing hash, profile hash] of each named golden case, built here."""
    out = {}
    for name in names:
        spec, seed = GOLDEN[name][:2]
        p = build_packing(spec, np.random.default_rng(seed))
        box = (spec.box.lx, spec.box.ly, spec.box.height)
        x = np.linspace(0.0, spec.box.lx, 201)
        window = Window(z0=0.2 * spec.box.height, z1=0.6 * spec.box.height)
        profile = porosity_profile(p.centers, p.radii, box, x, axis="x", window=window)
        out[name] = [int(p.n_spheres), _digest(p.centers, p.radii, p.status, p.supports,
                                               p.size_class), _digest(profile)]
    return out


@pytest.mark.parametrize("name", list(GOLDEN))
def test_golden_packing_and_profile_are_unchanged(name):
    assert golden_hashes([name])[name] == list(GOLDEN[name][2:])


def test_golden_packings_do_not_depend_on_the_compile_target(target_caches):
    """The same packings with the kernels compiled for generic x86-64 (no FMA, no AVX), in a
    fresh process with the generic target's own cache (numba keys its cache by CPU anyway),
    which the reference-count guard has filled when it ran first."""
    names = ["mono-r0.05-K0", "binary-fig4-K0", "hamaker-wall"]
    env = {**os.environ, "NUMBA_CPU_NAME": "generic",
           "NUMBA_CACHE_DIR": str(target_caches / "generic")}
    code = ("import json, sys; sys.path.insert(0, 'tests'); from test_golden import golden_hashes;"
            f" print(json.dumps(golden_hashes({names!r})))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, timeout=900, check=True,
                            cwd=os.path.dirname(os.path.dirname(__file__)))
    got = json.loads(result.stdout.strip().splitlines()[-1])
    assert got == {name: list(GOLDEN[name][2:]) for name in names}
