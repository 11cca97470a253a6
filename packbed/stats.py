"""Ensemble statistics over independent packings: mean, standard error and count per point.

Samples are kept whole, keyed by an integer sample id, and statistics are always computed over
the samples stacked in increasing id order. Partial ensembles from several ranks or runs can
therefore be merged in any split and any order and give bit-identical results to one ensemble
holding every sample.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Summary:
    """Per-point mean, standard error of the mean (ddof=1) and number of finite samples.

    ``sem`` is nan where fewer than two samples are finite (no spread can be estimated), and
    ``mean`` is nan where none is. Scalars give 0-d arrays.
    """

    mean: np.ndarray
    sem: np.ndarray
    n: np.ndarray


def summarize(samples) -> Summary:
    """Statistics over the first axis of ``samples`` (one row per independent sample).

    NaN entries count as missing for that point only. Two passes (mean, then squared
    deviations) in row order, so the result depends only on the rows and their order. With one
    finite sample the variance is 0/0 = nan, with none the mean is too.
    """
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim < 1:
        raise ValueError("samples need a leading sample axis")
    finite = np.isfinite(x)
    n = np.count_nonzero(finite, axis=0)
    filled = np.where(finite, x, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = filled.sum(axis=0) / n
        dev = np.where(finite, x - mean, 0.0)
        var = (dev * dev).sum(axis=0) / (n - 1)
        sem = np.sqrt(var / n)
    return Summary(mean=mean, sem=sem, n=n)


class Ensemble:
    """Per-sample arrays of equal shape (profiles, or scalars such as bulk porosity), by id."""

    def __init__(self, samples: Mapping[int, np.ndarray] | None = None):
        self._samples: dict[int, np.ndarray] = {}
        self._shape: tuple[int, ...] | None = None
        for sample_id, values in (samples or {}).items():
            self.add(sample_id, values)

    def __len__(self) -> int:
        return len(self._samples)

    @property
    def ids(self) -> np.ndarray:
        """Sample ids in increasing order."""
        return np.array(sorted(self._samples), dtype=np.int64)

    @property
    def shape(self) -> tuple[int, ...] | None:
        """Shape of one sample (None while empty)."""
        return self._shape

    def add(self, sample_id: int, values) -> None:
        """Add one sample; ids must be unique (a repeated id would count a packing twice)."""
        if isinstance(sample_id, bool) or not isinstance(sample_id, (int, np.integer)):
            raise TypeError(f"sample id must be an integer, got {sample_id!r}")
        key = int(sample_id)
        if key in self._samples:
            raise ValueError(f"sample id {key} already present")
        arr = np.array(values, dtype=np.float64)
        if self._shape is not None and arr.shape != self._shape:
            raise ValueError(f"sample {key} has shape {arr.shape}, ensemble holds {self._shape}")
        arr.setflags(write=False)
        self._shape = arr.shape
        self._samples[key] = arr

    def merge(self, *others: Ensemble) -> Ensemble:
        """A new ensemble holding the samples of this one and of ``others`` (ids disjoint)."""
        out = Ensemble(self._samples)
        for other in others:
            for sample_id, values in other._samples.items():
                out.add(sample_id, values)
        return out

    def to_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(ids, values) in id order, values stacked along a leading axis: for I/O and gathers."""
        ids = self.ids
        if not ids.size:
            raise ValueError("empty ensemble")
        return ids, np.stack([self._samples[int(i)] for i in ids])

    @classmethod
    def from_arrays(cls, ids, values) -> Ensemble:
        """Inverse of ``to_arrays``."""
        ids = np.asarray(ids)
        values = np.asarray(values, dtype=np.float64)
        if ids.ndim != 1 or values.shape[:1] != ids.shape:
            raise ValueError(f"ids {ids.shape} and values {values.shape} do not match")
        out = cls()
        for sample_id, row in zip(ids.tolist(), values, strict=True):
            out.add(sample_id, row)
        return out

    def summary(self) -> Summary:
        """Mean, standard error and count per point over all samples, in sample-id order."""
        return summarize(self.to_arrays()[1])


def combine(parts: Iterable[Ensemble]) -> Ensemble:
    """Merge partial ensembles (from ranks or runs) into one; the order of parts is irrelevant."""
    return Ensemble().merge(*parts)
