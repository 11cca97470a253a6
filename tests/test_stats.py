"""Ensemble statistics: known variance, bit-identical merging, missing values, n = 1."""

import numpy as np
import pytest

from packbed.stats import Ensemble, Summary, combine, summarize


def test_sem_matches_sigma_over_sqrt_n():
    rng = np.random.default_rng(0)
    sigma, n = 2.0, 400
    samples = 0.4 + sigma * rng.standard_normal((n, 300))
    s = summarize(samples)
    np.testing.assert_array_equal(s.n, n)
    np.testing.assert_allclose(s.mean, samples.mean(axis=0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.sem, samples.std(axis=0, ddof=1) / np.sqrt(n), rtol=1e-13)
    # over 300 points the estimated SE scatters by 1/sqrt(2(n - 1)) around sigma / sqrt(n)
    assert np.mean(s.sem) == pytest.approx(sigma / np.sqrt(n), rel=0.01)
    # and the means scatter around the true mean by about that SE
    assert np.std(s.mean - 0.4) == pytest.approx(sigma / np.sqrt(n), rel=0.15)


def test_single_sample_has_nan_sem_without_warnings():
    e = Ensemble({7: [0.4, 0.5]})
    s = e.summary()
    np.testing.assert_array_equal(s.mean, [0.4, 0.5])
    assert np.all(np.isnan(s.sem))
    np.testing.assert_array_equal(s.n, [1, 1])


def test_missing_values_count_per_point():
    samples = np.array([[1.0, np.nan, 3.0], [3.0, np.nan, np.nan], [5.0, 2.0, np.nan]])
    s = summarize(samples)
    np.testing.assert_array_equal(s.n, [3, 1, 1])
    np.testing.assert_array_equal(s.mean, [3.0, 2.0, 3.0])
    assert s.sem[0] == pytest.approx(2.0 / np.sqrt(3))
    assert np.isnan(s.sem[1])
    assert np.isnan(s.sem[2])
    empty = summarize(np.full((2, 1), np.nan))
    assert np.isnan(empty.mean[0])
    assert empty.n[0] == 0


def _bits(summary: Summary) -> bytes:
    return b"".join(
        np.ascontiguousarray(a).tobytes() for a in (summary.mean, summary.sem, summary.n)
    )


@pytest.mark.parametrize("shape", [(), (257,)])
def test_merging_partials_is_bit_identical(shape):
    rng = np.random.default_rng(42)
    ids = rng.permutation(1000)[:97]
    values = {int(i): rng.lognormal(size=shape) for i in ids}
    whole = Ensemble(values).summary()
    for trial in range(20):
        order = rng.permutation(ids)
        cuts = np.sort(rng.choice(np.arange(1, ids.size), size=trial % 6, replace=False))
        parts = [
            Ensemble({int(i): values[int(i)] for i in chunk}) for chunk in np.split(order, cuts)
        ]
        rng.shuffle(parts)
        assert _bits(combine(parts).summary()) == _bits(whole)
        assert _bits(parts[0].merge(*parts[1:]).summary()) == _bits(whole)


def test_round_trip_through_arrays():
    e = Ensemble({5: [1.0, 2.0], 2: [3.0, 4.0]})
    ids, values = e.to_arrays()
    np.testing.assert_array_equal(ids, [2, 5])
    np.testing.assert_array_equal(values, [[3.0, 4.0], [1.0, 2.0]])
    back = Ensemble.from_arrays(ids, values)
    assert _bits(back.summary()) == _bits(e.summary())
    assert len(back) == 2
    assert back.shape == (2,)


def test_scalar_ensemble():
    e = Ensemble()
    for k, v in enumerate([0.41, 0.43, 0.42]):
        e.add(k, v)
    s = e.summary()
    assert s.mean.shape == ()
    assert float(s.mean) == pytest.approx(0.42)
    assert float(s.sem) == pytest.approx(0.01 / np.sqrt(3))


def test_rejects_duplicates_and_mismatches():
    e = Ensemble({1: [0.0, 1.0]})
    with pytest.raises(ValueError, match="already present"):
        e.merge(Ensemble({1: [0.0, 1.0]}))
    with pytest.raises(ValueError, match="has shape"):
        e.add(2, [0.0])
    with pytest.raises(TypeError, match="integer"):
        e.add(2.5, [0.0, 1.0])
    with pytest.raises(ValueError, match="empty"):
        Ensemble().summary()
    with pytest.raises(ValueError, match="do not match"):
        Ensemble.from_arrays([1, 2], np.zeros((3, 2)))


def test_samples_are_frozen_copies():
    values = np.array([1.0, 2.0])
    e = Ensemble({0: values})
    values[0] = 9.0
    assert e.to_arrays()[1][0, 0] == 1.0
