"""Shared fixtures for the engine tests."""

import pytest
from engine_helpers import make_packing


@pytest.fixture(scope="session")
def mono_k0():
    """Monodisperse r = 0.02, K = 0, unit cube (about 15,000 spheres)."""
    return make_packing((0.02,), (1.0,), k=0.0, seed=11)


@pytest.fixture(scope="session")
def binary_bed():
    """Binary r = 0.05 / 0.005, 24 vol% fines, K = 0, in a 0.4 x 0.4 x 0.25 box (two classes)."""
    return make_packing((0.05, 0.005), (0.76, 0.24), k=0.0, box=(0.4, 0.4, 0.25), seed=7)


@pytest.fixture(scope="session")
def target_caches(tmp_path_factory):
    """Root of the numba caches compiled for other CPU targets, one folder per target: the
    reference-count guard compiles each target into it, and a later test that runs a target's
    code (the golden packings compiled for generic) loads it from there instead of compiling
    again (90 s on a 2-core machine). Run alone, such a test compiles into it itself."""
    return tmp_path_factory.mktemp("target-caches")
