"""What a strategy sees of one room: its measured history, as sufficient statistics."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


A = TypeVar("A", bound=NDArray[Any])


def _readonly(a: A) -> A:
    """A read-only view of ``a``."""
    v = a.view()
    v.setflags(write=False)
    return v


class RoomHistory:
    """The measured history of one room over M machines, as sufficient statistics.

    Per machine: the count n_m, the sum and the sum of squares of its measured coverages; from
    them the mean (NaN where unmeasured, the ``obs`` the recommender takes) and the sample
    variance (ddof=1, NaN where n_m < 2). ``total`` is the number of trials so far, so the next
    trial is t = total + 1. Build it empty and ``update``, or ``from_trials`` from the stored
    (arm, coverage) pairs. The array properties are read-only views, kept up to date as the
    history grows (an update recomputes the one machine's mean and variance, by the same
    formulas as a whole recomputation, bit for bit). ``own_row`` is the room's
    own row in R once it has joined it (-1: none): the recommender never takes it as a neighbour.
    ``features`` are the room's map features, if known (``neo-map`` reads them). ``state`` is
    where a strategy may keep what it derived from the history (``gaussian``'s posterior), with
    the trial count it reflects: a history grown by ``update`` lets it update that by the last
    trial instead of recomputing it.
    """

    def __init__(self, n_machines: int, own_row: int = -1) -> None:
        if n_machines < 1:
            raise ValueError(f"n_machines must be >= 1, got {n_machines}")
        if own_row < -1:
            raise ValueError(f"own_row must be a row of R or -1, got {own_row}")
        self.own_row = int(own_row)
        self.features: FloatArray | None = None
        """The room's map features (``formats.mapfeatures``), when its map is known."""
        self._counts = np.zeros(n_machines, dtype=np.int64)
        self._coverage_sum = np.zeros(n_machines)
        self._coverage_sum_sq = np.zeros(n_machines)
        self._counts_view = _readonly(self._counts)
        self._sums_view = _readonly(self._coverage_sum)
        self._sumsq_view = _readonly(self._coverage_sum_sq)
        self._total = 0
        self._measured = 0
        self._means = np.full(n_machines, np.nan)
        self._variances = np.full(n_machines, np.nan)
        self._stats = _readonly(self._means), _readonly(self._variances)
        self.scratch = np.empty(n_machines, dtype=np.intp)
        """A buffer of one index per machine that a decision may write into (its candidates)."""
        self.last: tuple[int, float] | None = None
        """The last trial recorded by ``update`` (arm, coverage); None after a bulk rebuild."""
        self.state: dict[object, Any] = {}
        """What a strategy keeps of this room between its decisions (its posterior, updated by
        the last trial), keyed by the strategy; empty in a rebuilt or copied history."""

    @classmethod
    def from_trials(cls, n_machines: int, trials: Iterable[tuple[int, float]]) -> RoomHistory:
        """Rebuild a history from its (arm, coverage) trials, in any order."""
        h = cls(n_machines)
        for arm, coverage in trials:
            h.update(arm, coverage)
        return h

    @classmethod
    def from_sums(
        cls, n_machines: int, rows: Iterable[tuple[int, int, float, float]], own_row: int = -1
    ) -> RoomHistory:
        """Rebuild a history from per-machine (arm, count, sum, sum of squares), as SQL gives."""
        h = cls(n_machines, own_row)
        for arm, count, total, total_sq in rows:
            if not 0 <= arm < n_machines:
                raise ValueError(f"arm {arm} out of range [0, {n_machines})")
            h._counts[arm] += int(count)
            h._coverage_sum[arm] += float(total)
            h._coverage_sum_sq[arm] += float(total_sq)
        h._refresh()
        return h

    def _refresh(self) -> None:
        """Recompute the total, means and variances from the sums (after a bulk change)."""
        self._total = int(self._counts.sum())
        self._measured = int(np.count_nonzero(self._counts))
        self._means = _means(self._counts, self._coverage_sum)
        self._variances = _variances(self._counts, self._coverage_sum, self._coverage_sum_sq)
        self._stats = _readonly(self._means), _readonly(self._variances)

    def update(self, arm: int, coverage: float) -> None:
        """Record one trial of ``arm`` that measured ``coverage``."""
        if not 0 <= arm < self.n_machines:
            raise ValueError(f"arm {arm} out of range [0, {self.n_machines})")
        x = float(coverage)
        if not np.isfinite(x):
            raise ValueError(f"coverage must be finite, got {coverage}")
        self._counts[arm] += 1
        self._coverage_sum[arm] += x
        self._coverage_sum_sq[arm] += x * x
        self._total += 1
        self.last = (int(arm), x)
        n = int(self._counts[arm])
        self._measured += n == 1
        s = float(self._coverage_sum[arm])
        self._means[arm] = s / n
        if n > 1:
            ss = float(self._coverage_sum_sq[arm]) - s * s / n
            self._variances[arm] = max(ss / (n - 1), 0.0)

    def copy(self) -> RoomHistory:
        """An independent copy."""
        h = RoomHistory(self.n_machines, self.own_row)
        h.features = self.features
        h._counts[:] = self._counts
        h._coverage_sum[:] = self._coverage_sum
        h._coverage_sum_sq[:] = self._coverage_sum_sq
        h._refresh()
        return h

    @property
    def n_machines(self) -> int:
        """M, the number of machines."""
        return int(self._counts.size)

    @property
    def total(self) -> int:
        """Trials so far."""
        return self._total

    @property
    def measured(self) -> int:
        """Machines measured at least once."""
        return self._measured

    @property
    def counts(self) -> IntArray:
        """n_m: how often each machine was measured."""
        return self._counts_view

    @property
    def sums(self) -> FloatArray:
        """Sum of each machine's measured coverages."""
        return self._sums_view

    @property
    def sumsq(self) -> FloatArray:
        """Sum of squares of each machine's measured coverages."""
        return self._sumsq_view

    @property
    def means(self) -> FloatArray:
        """Sample mean per machine, NaN where unmeasured (the recommender's obs)."""
        return self._stats[0]

    @property
    def variances(self) -> FloatArray:
        """Sample variance (ddof=1) per machine, NaN where measured fewer than twice."""
        return self._stats[1]


def _means(n: IntArray, sums: FloatArray) -> FloatArray:
    """sum / n, NaN where n = 0."""
    out = np.full(n.size, np.nan)
    np.divide(sums, n, out=out, where=n > 0)
    return out


def _variances(n: IntArray, sums: FloatArray, sumsq: FloatArray) -> FloatArray:
    """(sumsq - sum^2 / n) / (n - 1), at least 0, NaN where n < 2."""
    ss = sumsq - np.divide(sums**2, n, out=np.zeros(n.size), where=n > 0)
    var = np.full(n.size, np.nan)
    np.divide(ss, n - 1, out=var, where=n > 1)
    np.maximum(var, 0.0, out=var, where=n > 1)
    return var
