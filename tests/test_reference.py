"""J0 against tabulated values, Mueller's correlation against its derived landmarks, and the
linear packing model of mixtures against a binary case computed by hand."""

import numpy as np
import pytest

from packbed.reference import j0, mixture_porosity, mueller_parameters, mueller_porosity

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


def test_linear_packing_model_of_a_binary_mixture_by_hand():
    """d2/d1 = 0.1, 24 % fines, eps0 = 0.42 (V0 = 1/0.58 = 1.724138): by hand f(0.1) =
    0.9^3.3 + 0.28 * 0.9^2.7 = 0.916993 and g(0.1) = 0.9^2 + 0.04 * 0.9^3.7 = 0.837087, so
    V1 = V0 (0.76 + 0.24 (1 - f)) = 1.344693 (coarse bed, fines in its voids) exceeds
    V2 = (V0 - (V0 - 1) g) 0.76 + 0.24 V0 = 1.263452, and eps = 1 - 1/V1 = 0.256336 (the anchors'
    0.256)."""
    assert mixture_porosity([1.0, 0.1], [0.76, 0.24], 0.42) == pytest.approx(0.256336, abs=2e-6)
    # The order of the sizes does not matter; one size alone, or given twice, packs at eps0.
    assert mixture_porosity([0.1, 1.0], [0.24, 0.76], 0.42) == pytest.approx(0.256336, abs=2e-6)
    assert mixture_porosity([1.0], [1.0], 0.42) == pytest.approx(0.42, abs=1e-15)
    assert mixture_porosity([1.0, 1.0], [0.3, 0.7], 0.42) == pytest.approx(0.42, abs=1e-15)


def test_furnas_limit_of_a_binary_mixture():
    """Infinitely different sizes: the least porosity eps0^2 at fines fraction eps0/(1 + eps0)
    (0.176 at 0.296 for eps0 = 0.42); on either side it is higher."""
    best = 0.42 / 1.42
    assert mixture_porosity([1.0, 0.1], [1 - best, best], 0.42, ideal=True) == pytest.approx(
        0.42**2, abs=1e-12)
    for fines in (best - 0.05, best + 0.05):
        assert mixture_porosity([1.0, 0.1], [1 - fines, fines], 0.42, ideal=True) > 0.42**2 + 0.01


def test_mixture_porosity_refuses_bad_input():
    with pytest.raises(ValueError, match="sum to 1"):
        mixture_porosity([1.0, 0.1], [0.5, 0.6], 0.42)
    with pytest.raises(ValueError, match="mono_porosity"):
        mixture_porosity([1.0, 0.1], [0.5, 0.5], 1.0)
    with pytest.raises(ValueError, match="positive"):
        mixture_porosity([1.0, 0.0], [0.5, 0.5], 0.42)
