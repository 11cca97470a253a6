"""Measurement helpers shared by the engine tests (imported by name, unlike conftest)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from packbed.packing import Box, ConstantAdhesion, DiscreteSizes, PackingSpec, build_packing


def core_packing_fraction(packing, margin, z_low, z_high):
    """Solid fraction of the core [margin, L - margin]^2 x [z_low, z_high], by sphere centres.

    Counting each sphere whose centre lies in the core with its whole volume is unbiased in a
    homogeneous region (spheres poking out balance those poking in), and independent of the
    profile code.
    """
    c, r = packing.centers, packing.radii
    box = packing.spec.box
    inside = (
        (c[:, 0] > margin)
        & (c[:, 0] < box.lx - margin)
        & (c[:, 1] > margin)
        & (c[:, 1] < box.ly - margin)
        & (c[:, 2] > z_low)
        & (c[:, 2] < z_high)
    )
    volume = (box.lx - 2 * margin) * (box.ly - 2 * margin) * (z_high - z_low)
    return float(np.sum(4.0 / 3.0 * np.pi * r[inside] ** 3) / volume)


def make_packing(radii, fractions, k=0.0, box=(1.0, 1.0, 1.0), seed=0, **kwargs):
    """A packing of the given fractions in a box, from a fixed seed."""
    spec = PackingSpec(
        sizes=DiscreteSizes(tuple(radii), tuple(fractions)),
        box=Box(*box),
        adhesion=ConstantAdhesion(k),
        **kwargs,
    )
    return build_packing(spec, np.random.default_rng(seed))


def interpreted(module: str, function: str):
    """What tests/<module>.py's function() returns (JSON) in a subprocess with
    NUMBA_DISABLE_JIT=1: the kernels run as plain Python there."""
    script = (
        "import sys, json; sys.path.insert(0, 'tests')\n"
        f"from {module} import {function}\n"
        f"print(json.dumps({function}()))\n"
    )
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(root))
    done = subprocess.run([sys.executable, "-c", script], cwd=root, env=env, check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout)
