"""scripts/tube_validation.py's own arithmetic: Mueller's correlation and the profile extrema."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "tube_validation.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("tube_validation", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bessel_j0_against_tabulated_values(script):
    """J0 at 0, 1, 2 and its first zero 2.404825557695773 (Abramowitz & Stegun table 9.1)."""
    got = script._bessel_j0(np.array([0.0, 1.0, 2.0, 2.404825557695773]))
    assert got == pytest.approx([1.0, 0.7651976865579666, 0.2238907791412357, 0.0], abs=1e-12)


def test_mueller_is_one_at_the_wall_and_its_bulk_far_away(script):
    """eps(0) = 1; far from the wall the bulk value 0.365 + 0.220 / (D/d)."""
    assert script.mueller(np.array([0.0]), 20.0)[0] == pytest.approx(1.0, abs=1e-12)
    assert script.mueller(np.array([60.0]), 20.0)[0] == pytest.approx(0.365 + 0.011, abs=1e-6)


def test_first_minimum_and_the_maximum_after_it(script):
    """On a damped cosine 1 - cos-like profile the extrema fall where they are built."""
    s = np.linspace(0.0, 4.0, 4001)
    eps = 0.4 + 0.6 * np.cos(2 * math.pi * s / 0.9) * np.exp(-s)
    found = script._extrema(s, eps)
    assert found["min1_position"] == pytest.approx(0.45 - 0.9 / (2 * math.pi) * math.atan(
        0.9 / (2 * math.pi)), abs=2e-3)
    assert found["max1_position"] > found["min1_position"]
    assert found["min1_value"] < 0.4 < found["max1_value"]
