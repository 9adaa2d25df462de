"""kNN collaborative filter over the rating matrix (paper IV-C, Alg. 1; SPEC "The recommender").

R has shape (rooms, machines), NaN where a room has no rating of a machine. The current room's
observations ``obs`` have length M, NaN where the machine was not measured (several runs of one
machine enter as their mean).

Definitions used here (the team's reading, with the choices the paper leaves open):

- distance(room, q) = sqrt((sum over common machines of (obs_m - R[q, m])^2 + s D0) /
  (n_common + s)): the RMS difference over the machines both have, shrunk towards the typical
  one, D0 = twice the mean column variance of R (the expected squared difference of two rooms'
  ratings), by ``shrink`` = s pseudo-machines. Rooms that share many machines keep their own
  distance; a partial row (a fleet room) that shares few counts as farther, however well it
  matches on them. With every row full, n_common is the same for all and the ranking is that of
  the plain RMS difference. Fewer than min(``min_overlap``, machines measured) common machines:
  q is no neighbour (full rows always qualify).
- ``exclude``: a row that is never a neighbour (the room's own row once it has joined R).
- neighbours: the k valid rooms of smallest distance, ties to the lower room index.
- PredCoverage(m): mean of R[q, m] over the neighbours that rate m; PredVariance(m): their sample
  variance (ddof=1). Fewer than 2 such neighbours: the database-wide variance of column m; none:
  the database-wide mean of column m too.
- obs all NaN, or no valid neighbour: the database-wide mean and variance (ddof=1) of each column.
- The fast path is numba kernels (``_kernels``: the neighbour scan and the aggregate, and one
  kernel that runs both with the room's level); ``_knn_reference`` is their twin.
- ``candidates`` > 0 (for an R of 100,000s of rooms): a room that measured more than
  ``INDEX_MIN_MEASURED`` machines has its neighbours looked for among that many candidate rows
  from an approximate index (``_index``): screened by a float32 guess of the same distance over
  R stored as bytes, the best of them scored with the exact distance; the others, and every
  room with ``candidates`` 0, are scored against all of R (exact).
- A column with no rating: mean 0, variance 0.25 (the largest variance of a value in [0, 1], i.e.
  "unknown"); a column with a single rating: that rating, variance 0.25.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from recommend._index import KnnIndex
from recommend._kernels import (
    knn_aggregate,
    knn_neighbours,
    knn_predict,
    level_factor,
    score_candidates,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

UNKNOWN_MEAN = 0.0
UNKNOWN_VAR = 0.25
INDEX_MIN_MEASURED = 8
"""With the index, a room that measured at most this many machines is still scored against all
of R (a scan of that many columns costs less than the index, which needs more to place it)."""


@dataclass(frozen=True, slots=True)
class Prediction:
    """Predicted mean and variance per machine, and the neighbour rooms used (nearest first)."""

    mean: FloatArray
    var: FloatArray
    neighbours: IntArray


def column_stats(R: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Nan-aware mean and variance (ddof=1) per column, with the fallbacks of the module doc."""
    mask = ~np.isnan(R)
    cnt = mask.sum(axis=0)
    R0 = np.where(mask, R, 0.0)
    mean = np.divide(R0.sum(axis=0), cnt, out=np.full(R.shape[1], UNKNOWN_MEAN), where=cnt > 0)
    dev = np.where(mask, R0 - mean, 0.0)
    ss = (dev * dev).sum(axis=0)
    var = np.divide(ss, cnt - 1, out=np.full(R.shape[1], UNKNOWN_VAR), where=cnt > 1)
    return mean, var


def rating_matrix(R: NDArray[np.floating] | FloatArray) -> FloatArray:
    """Return a C-contiguous float64 copy of R (rooms, machines), or raise ValueError."""
    arr = np.array(R, dtype=np.float64, order="C", copy=True)
    if arr.ndim != 2:
        raise ValueError(f"R must be 2-D (rooms, machines), got shape {arr.shape}")
    if np.isinf(arr).any():
        raise ValueError("R must not contain infinities (use NaN for missing ratings)")
    return arr


LEVEL_QUANTILE = 0.05
"""The database's range of room levels runs from this quantile to its complement."""


class KnnPredictor:
    """The kNN predictor over one rating matrix, with per-matrix work done once.

    With ``scale``, a room whose level (its measured means over the database means of the same
    machines) lies outside the range of the database rooms' levels (5th to 95th percentile) is
    first brought to the nearest end of that range, predicted there, and the prediction scaled
    back (means by the factor, variances by its square): a room whose coverages all run at a
    third of any database room's (a large real map) then finds neighbours by the shape of its
    ratings rather than their level, as user-mean normalisation does in collaborative filtering;
    a room within the range is predicted as it is.

    ``KnnPredictor(R, k, min_overlap=1)`` keeps R and its transpose, and the column means and
    variances; ``predict(obs)`` then runs one numba kernel (``_kernels.knn_predict``) in
    O(rooms * observed + k * machines). With ``candidates`` > 0 it also builds the approximate
    index (``_index``, one more byte a cell of R), and a room that measured more than
    ``INDEX_MIN_MEASURED`` machines costs O(leaves + candidates * machines) instead. The matrix
    is copied: later edits of the caller's array do not reach the predictor. ``k`` may be
    overridden per call (leave-one-out uses that).
    """

    def __init__(
        self,
        R: FloatArray,
        k: int,
        min_overlap: int = 1,
        scale: bool = False,
        shrink: float = 0.0,
        candidates: int = 0,
    ) -> None:
        arr = rating_matrix(R)
        self.scale = bool(scale)
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        if min_overlap < 1:
            raise ValueError(f"min_overlap must be >= 1, got {min_overlap}")
        if not shrink >= 0 or not np.isfinite(shrink):
            raise ValueError(f"shrink must be >= 0, got {shrink}")
        self.k = int(k)
        self.min_overlap = int(min_overlap)
        self.shrink = float(shrink)
        if candidates < 0:
            raise ValueError(f"candidates must be >= 0, got {candidates}")
        self._R = arr
        self._RT = np.ascontiguousarray(arr.T)
        self._full: NDArray[np.bool_] = np.asarray(~np.isnan(arr).any(axis=0))
        """The machines every room of R rates (the kNN's scan of them needs no test)."""
        self.column_mean, self.column_var = column_stats(arr)
        self.typical_d2 = typical_d2(arr, self.column_var)
        self.room_features: FloatArray | None = None
        """The map features of R's rooms (rows of R; NaN rows have none), when their loader
        knows them: what ``neo-map`` finds neighbours in feature space by."""
        levels = self._levels(arr)
        self.level_range = (
            (
                float(np.quantile(levels, LEVEL_QUANTILE)),
                float(np.quantile(levels, 1 - LEVEL_QUANTILE)),
            )
            if levels.size
            else (1.0, 1.0)
        )
        self.index = (
            KnnIndex.build(arr, self.column_mean, int(candidates))
            if 0 < candidates < arr.shape[0]
            else None
        )
        for a in (self._R, self._RT, self._full, self.column_mean, self.column_var):
            a.setflags(write=False)

    @property
    def nbytes(self) -> int:
        """Memory held by the predictor's arrays (R, its transpose, the index)."""
        return self._R.nbytes + self._RT.nbytes + (self.index.nbytes if self.index else 0)

    @property
    def ratings(self) -> FloatArray:
        """The rating matrix (read-only, NaN where missing)."""
        return self._R

    @property
    def n_rooms(self) -> int:
        """Number of database rooms."""
        return int(self._R.shape[0])

    @property
    def n_machines(self) -> int:
        """Number of machines (columns)."""
        return int(self._R.shape[1])

    def _check(self, obs: FloatArray, k: int | None, exclude: int = -1) -> tuple[FloatArray, int]:
        """Validate ``obs``, ``k`` and ``exclude``; return obs as contiguous float64 and k."""
        o = np.array(obs, dtype=np.float64, order="C")  # fresh, writable: one numba signature
        if o.shape != (self.n_machines,):
            raise ValueError(f"obs must have shape ({self.n_machines},), got {o.shape}")
        if np.isinf(o).any():
            raise ValueError("obs must not contain infinities (NaN marks unmeasured machines)")
        kk = self.k if k is None else int(k)
        if kk < 1:
            raise ValueError(f"k must be >= 1, got {kk}")
        if not -1 <= exclude < self.n_rooms:
            raise ValueError(f"exclude must be a row of R or -1, got {exclude}")
        return o, kk

    def neighbours(self, obs: FloatArray, k: int | None = None, exclude: int = -1) -> IntArray:
        """The k nearest valid rooms to ``obs`` but row ``exclude``, nearest first."""
        o, kk = self._check(obs, k, exclude)
        return self._neighbours(o, kk, exclude)

    def _neighbours(self, o: FloatArray, kk: int, exclude: int) -> IntArray:
        nb = np.empty(min(kk, self.n_rooms), dtype=np.intp)
        args = (kk, self.min_overlap, self.shrink, self.typical_d2, exclude, nb)
        if self.index is not None and int(np.count_nonzero(~np.isnan(o))) > INDEX_MIN_MEASURED:
            rows = self.index.candidate_rows(
                o, kk, self.min_overlap, self.shrink * self.typical_d2, self.shrink
            )
            c = score_candidates(self._R, rows, o, *args)
        else:
            c = knn_neighbours(self._RT, self._full, o, *args)
        return nb[:c]

    def exact_neighbours(
        self, obs: FloatArray, k: int | None = None, exclude: int = -1
    ) -> IntArray:
        """The k nearest valid rooms scored against all of R, index or not (its recall's truth)."""
        o, kk = self._check(obs, k, exclude)
        nb = np.empty(min(kk, self.n_rooms), dtype=np.intp)
        args = (kk, self.min_overlap, self.shrink, self.typical_d2, exclude, nb)
        return nb[: knn_neighbours(self._RT, self._full, o, *args)]

    def _levels(self, arr: FloatArray) -> FloatArray:
        """Each database room's level: its mean rating over the column means of the same cells."""
        seen = ~np.isnan(arr)
        base = np.where(seen, self.column_mean, 0.0).sum(axis=1)
        total = np.where(seen, arr, 0.0).sum(axis=1)
        ok = base > 0
        return np.asarray(total[ok] / base[ok])

    def room_scale(self, obs: FloatArray) -> float:
        """How far the room's level lies outside the database's range (1 inside it, or off).

        The level is the mean of the room's measured coverages over the mean of the database's
        column means of the same machines (both summed as numpy sums, ``_kernels.numpy_sum``)."""
        if not self.scale:
            return 1.0
        o = np.asarray(obs, dtype=np.float64)
        lo, hi = self.level_range
        return float(level_factor(o, self.column_mean, lo, hi, np.empty(o.shape[0])))

    def predict(self, obs: FloatArray, k: int | None = None, exclude: int = -1) -> Prediction:
        """PredCoverage and PredVariance for every machine given the room's ``obs``.

        ``exclude``: a row of R that is not to be a neighbour (the room's own), or -1.
        """
        o, kk = self._check(obs, k, exclude)
        return self._scaled(o, kk, exclude)

    def predict_measured(self, means: FloatArray, exclude: int = -1) -> Prediction:
        """``predict(means, exclude=exclude)`` for a room's means that are already valid (a
        ``RoomHistory``'s: one per machine, finite or NaN), without checking them again."""
        if means.shape != (self.n_machines,):
            raise ValueError(f"obs must have shape ({self.n_machines},), got {means.shape}")
        if not -1 <= exclude < self.n_rooms:
            raise ValueError(f"exclude must be a row of R or -1, got {exclude}")
        return self._scaled(np.array(means, dtype=np.float64, order="C"), self.k, exclude)

    def _scaled(self, o: FloatArray, kk: int, exclude: int) -> Prediction:
        if self.index is None:  # the whole prediction in one kernel
            mean, var = np.empty(self.n_machines), np.empty(self.n_machines)
            nb = np.empty(min(kk, self.n_rooms), dtype=np.intp)
            lo, hi = self.level_range
            c = knn_predict(
                self._R, self._RT, self._full, o, kk, self.min_overlap, self.shrink,
                self.typical_d2, exclude, self.column_mean, self.column_var, self.scale, lo, hi,
                mean, var, nb,
            )  # fmt: skip
            return Prediction(mean, var, nb[:c])
        f = self.room_scale(o)
        if f != 1.0:
            p = self._predict(o / f, kk, exclude)
            return Prediction(p.mean * f, p.var * f * f, p.neighbours)
        return self._predict(o, kk, exclude)

    def _predict(self, o: FloatArray, kk: int, exclude: int) -> Prediction:
        nb = self._neighbours(o, kk, exclude)
        if nb.size == 0:
            return Prediction(self.column_mean.copy(), self.column_var.copy(), nb)
        mean = np.empty(self.n_machines)
        var = np.empty(self.n_machines)
        knn_aggregate(self._R, nb, self.column_mean, self.column_var, mean, var)
        return Prediction(mean, var, nb)


def typical_d2(R: FloatArray, column_var: FloatArray) -> float:
    """D0: twice the mean variance of R's columns with two or more ratings (0 if none)."""
    rated = (~np.isnan(R)).sum(axis=0) >= 2
    return float(2.0 * column_var[rated].mean()) if rated.any() else 0.0


def predict(R: FloatArray, obs: FloatArray, k: int, min_overlap: int = 1) -> Prediction:
    """One-off kNN prediction (builds a ``KnnPredictor``; reuse one for repeated calls)."""
    return KnnPredictor(R, k, min_overlap).predict(obs)
