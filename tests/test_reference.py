"""J0 against tabulated values, and Mueller's correlation against its derived landmarks."""

import numpy as np
import pytest

from packbed.reference import j0, mueller_parameters, mueller_porosity

# J0 values computed to 30 digits with mpmath.besselj (rounded to double); the zeros are
# j_{0,1..3} of Abramowitz & Stegun table 9.5 (DLMF 10.21)
J0_VALUES = [
    (0.0, 1.0),
    (1.0, 0.7651976865579666),
    (5.0, -0.1775967713143383),
    (10.0, -0.2459357644513483),
    (24.9, 0.08324596835301549),
    (25.1, 0.10827567149994945),
    (30.0, -0.08636798358104021),
    (100.0, 0.019985850304223122),
]
J0_ZEROS = [2.404825557695773, 5.520078110286311, 8.653727912911012]


@pytest.mark.parametrize(("x", "value"), J0_VALUES)
def test_j0_values(x, value):
    assert j0(x) == pytest.approx(value, abs=1e-14)
    assert j0(-x) == j0(x)


@pytest.mark.parametrize("zero", J0_ZEROS)
def test_j0_zeros(zero):
    assert abs(j0(zero)) < 1e-15


def test_j0_arrays_and_continuity_at_the_switch():
    x = np.array([[1.0, 10.0], [24.999999, 25.000001]])
    out = j0(x)
    assert out.shape == (2, 2)
    assert out[0, 0] == pytest.approx(J0_VALUES[1][1], abs=1e-15)
    # derivative -J1(25) ~ 0.1254: the two sides differ only by that slope
    assert out[1, 1] - out[1, 0] == pytest.approx(-2e-6 * -0.12535, rel=1e-3)
    assert isinstance(j0(3.0), float)


def test_mueller_parameters():
    assert mueller_parameters() == (7.45, 0.315, 0.365)
    a, b, eps_b = mueller_parameters(15.0)
    assert (a, b, eps_b) == pytest.approx((7.45 - 0.75, 0.315 - 0.725 / 15, 0.365 + 0.22 / 15))
    with pytest.raises(ValueError, match="must exceed"):
        mueller_parameters(2.0)


def test_mueller_flat_wall_landmarks():
    s = np.linspace(0.0, 8.0, 80_001)
    eps = mueller_porosity(s)
    assert eps[0] == 1.0
    # derived in anchors.md: first minimum at 0.51 d, first maximum at 0.94 d, period 0.84 d
    first_min = s[np.argmin(eps[s < 0.8])]
    assert first_min == pytest.approx(0.51, abs=0.005)
    after = s > first_min
    first_max = s[after][np.argmax(np.where(s[after] < 1.3, eps[after], -1))]
    assert first_max == pytest.approx(0.94, abs=0.005)
    assert 2 * np.pi / mueller_parameters()[0] == pytest.approx(0.84, abs=0.005)
    # deviation from the bulk below 0.02 beyond about 4.4 d
    last = s[np.abs(eps - 0.365) >= 0.02].max()
    assert last == pytest.approx(4.4, abs=0.05)


def test_mueller_rescaled_to_a_simulated_bulk():
    s = np.array([0.0, 0.3, 20.0])
    eps = mueller_porosity(s, bulk=0.42)
    assert eps[0] == 1.0
    assert eps[2] == pytest.approx(0.42, abs=1e-3)
    base = mueller_porosity(s)
    # same shape, amplitude (1 - bulk) instead of (1 - 0.365)
    assert (eps[1] - 0.42) / 0.58 == pytest.approx((base[1] - 0.365) / 0.635)
    cylinder = mueller_porosity(0.0, 20.0)
    assert cylinder == 1.0
    with pytest.raises(ValueError, match="bulk porosity"):
        mueller_porosity(s, bulk=1.2)
    with pytest.raises(ValueError, match="non-negative"):
        mueller_porosity([-0.1])
