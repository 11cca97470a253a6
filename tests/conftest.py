"""Shared fixtures for the engine tests."""

import pytest
from engine_helpers import make_packing


@pytest.fixture(scope="session")
def mono_k0():
    """Monodisperse r = 0.02, K = 0, unit cube (about 15,000 spheres)."""
    return make_packing((0.02,), (1.0,), k=0.0, seed=11)
