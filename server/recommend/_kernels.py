"""numba kernels of the kNN predictor; ``_knn_reference.predict_reference`` is their slow twin."""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def knn_neighbours(
    R0T: NDArray[np.float64],
    WT: NDArray[np.float64],
    obs: NDArray[np.float64],
    k: int,
    min_overlap: int,
    shrink: float,
    typical_d2: float,
    exclude: int,
    nb_out: NDArray[np.intp],
) -> int:
    """Write the k nearest valid rooms into ``nb_out`` (nearest first, ties to lower index).

    R0T, WT: the ratings (0 where missing) and their 0/1 mask, transposed to (machines, rooms);
    obs: the room's observations, NaN where unmeasured; ``exclude``: a row that is never a
    neighbour (the room's own, or -1). A row must share min(min_overlap, measured) machines;
    its distance is sqrt((sum of squared differences + shrink * typical_d2) / (shared + shrink)).
    Returns the number of neighbours.
    """
    rooms = R0T.shape[1]
    d2 = np.zeros(rooms)
    n = np.zeros(rooms)
    measured = 0
    for m in range(obs.shape[0]):
        v = obs[m]
        if np.isnan(v):
            continue
        measured += 1
        r = R0T[m]
        w = WT[m]
        for q in range(rooms):
            diff = r[q] - v
            d2[q] += w[q] * (diff * diff)
            n[q] += w[q]
    cap = min(k, rooms)
    buf = np.empty(max(cap, 1), dtype=np.float64)
    lim = max(min(min_overlap, measured), 1)
    prior = shrink * typical_d2
    c = 0
    for q in range(rooms):
        if n[q] < lim or q == exclude:
            continue
        key = np.sqrt((d2[q] + prior) / (n[q] + shrink))
        if c < cap:
            pos = c
            c += 1
        elif key < buf[c - 1]:
            pos = c - 1
        else:
            continue
        while pos > 0 and buf[pos - 1] > key:
            buf[pos] = buf[pos - 1]
            nb_out[pos] = nb_out[pos - 1]
            pos -= 1
        buf[pos] = key
        nb_out[pos] = q
    return c


@njit(cache=True)
def knn_aggregate(
    R0: NDArray[np.float64],
    W: NDArray[np.bool_],
    nb: NDArray[np.intp],
    col_mean: NDArray[np.float64],
    col_var: NDArray[np.float64],
    mean_out: NDArray[np.float64],
    var_out: NDArray[np.float64],
) -> None:
    """Mean and sample variance of each column over the neighbour rows that rate it."""
    machines = R0.shape[1]
    cnt = np.zeros(machines, dtype=np.int64)
    acc = np.zeros(machines, dtype=np.float64)
    for i in range(nb.shape[0]):
        q = nb[i]
        for m in range(machines):
            if W[q, m]:
                acc[m] += R0[q, m]
                cnt[m] += 1
    for m in range(machines):
        mean_out[m] = acc[m] / cnt[m] if cnt[m] > 0 else col_mean[m]
        acc[m] = 0.0
    for i in range(nb.shape[0]):
        q = nb[i]
        for m in range(machines):
            if W[q, m]:
                diff = R0[q, m] - mean_out[m]
                acc[m] += diff * diff
    for m in range(machines):
        var_out[m] = acc[m] / (cnt[m] - 1) if cnt[m] > 1 else col_var[m]
