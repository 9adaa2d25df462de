"""numba kernels of the kNN predictor; ``_knn_reference.predict_reference`` is their slow twin.

They read R as it is, NaN where unrated (``RT``: the same, transposed), and run without the GIL.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True, error_model="numpy")
def knn_neighbours(
    RT: NDArray[np.float64],
    full: NDArray[np.bool_],
    obs: NDArray[np.float64],
    k: int,
    min_overlap: int,
    shrink: float,
    typical_d2: float,
    exclude: int,
    nb_out: NDArray[np.intp],
) -> int:
    """Write the k nearest valid rooms into ``nb_out`` (nearest first, ties to lower index).

    RT: the ratings transposed to (machines, rooms), NaN where unrated; ``full``: the machines
    every room rates (their loop needs no test); obs: the room's observations, NaN where
    unmeasured; ``exclude``: a row that is never a neighbour (the room's own, or -1). A row must
    share min(min_overlap, measured) machines; its distance is sqrt((sum of squared differences
    + shrink * typical_d2) / (shared + shrink)), the squares summed machine by machine in column
    order. Returns the number of neighbours.
    """
    rooms = RT.shape[1]
    d2 = np.zeros(rooms)
    n = np.zeros(rooms)
    measured = 0
    shared = 0.0  # the full machines measured: shared with every room
    for m in range(obs.shape[0]):
        v = obs[m]
        if np.isnan(v):
            continue
        measured += 1
        r = RT[m]
        if full[m]:
            shared += 1.0
            for q in range(rooms):
                diff = r[q] - v
                d2[q] += diff * diff
            continue
        for q in range(rooms):
            x = r[q]
            rated = x == x
            diff = x - v
            d2[q] += (diff * diff) if rated else 0.0
            n[q] += 1.0 if rated else 0.0
    for q in range(rooms):
        n[q] += shared  # counts are small integers: exact in any order
    lim = max(min(min_overlap, measured), 1)
    prior = shrink * typical_d2
    key = d2  # each room's distance, in place of its sum (one loop the compiler vectorises)
    for q in range(rooms):
        key[q] = np.sqrt((d2[q] + prior) / (n[q] + shrink))
    cap = min(k, rooms)
    buf = np.empty(max(cap, 1), dtype=np.float64)
    c = 0
    for q in range(rooms):
        # rows come in increasing order, so a tie never displaces a kept row: lower index wins
        if n[q] < lim or q == exclude or (c == cap and key[q] >= buf[c - 1]):
            continue
        c = _insert(buf, nb_out, c, cap, key[q], q)
    return c


@njit(cache=True, nogil=True, error_model="numpy")
def knn_aggregate(
    R: NDArray[np.float64],
    nb: NDArray[np.intp],
    col_mean: NDArray[np.float64],
    col_var: NDArray[np.float64],
    mean_out: NDArray[np.float64],
    var_out: NDArray[np.float64],
) -> None:
    """Mean and sample variance of each column over the neighbour rows that rate it.

    Each column's sums run over the neighbours in their order; an unrated cell adds 0.0 (which
    leaves a sum's bits as they are), so the loops over the columns have no branch and the
    compiler vectorises them across columns."""
    machines = R.shape[1]
    cnt = np.zeros(machines)
    acc = np.zeros(machines)
    for i in range(nb.shape[0]):
        row = R[nb[i]]
        for m in range(machines):
            x = row[m]
            rated = x == x
            acc[m] += x if rated else 0.0
            cnt[m] += 1.0 if rated else 0.0
    for m in range(machines):
        mean_out[m] = acc[m] / cnt[m] if cnt[m] > 0 else col_mean[m]
        acc[m] = 0.0
    for i in range(nb.shape[0]):
        row = R[nb[i]]
        for m in range(machines):
            x = row[m]
            diff = x - mean_out[m]
            acc[m] += (diff * diff) if x == x else 0.0
    for m in range(machines):
        var_out[m] = acc[m] / (cnt[m] - 1) if cnt[m] > 1 else col_var[m]


SCALE_MIN, SCALE_MAX = 0.02, 50.0
"""Bounds of a room's level (``knn.KnnPredictor``'s room scaling)."""


@njit(cache=True, nogil=True, error_model="numpy")
def level_factor(
    obs: NDArray[np.float64], col_mean: NDArray[np.float64], lo: float, hi: float,
    buf: NDArray[np.float64],
) -> float:  # fmt: skip
    """How far the room's level lies outside [lo, hi]: 1 inside it (or with nothing measured).

    The level is the mean of the room's measured coverages over the mean of the column means of
    the same machines (numpy sums, ``numpy_sum``), clipped to [SCALE_MIN, SCALE_MAX]; ``buf``
    is scratch of the room's length."""
    own, base, seen = measured_means(obs, col_mean, buf)
    if seen == 0 or base <= 0:
        return 1.0
    level = min(max(own / base, SCALE_MIN), SCALE_MAX)
    return level / min(max(level, lo), hi)


@njit(cache=True, nogil=True, error_model="numpy")
def knn_predict(
    R: NDArray[np.float64], RT: NDArray[np.float64], full: NDArray[np.bool_],
    obs: NDArray[np.float64], k: int,
    min_overlap: int, shrink: float, typical_d2: float, exclude: int,
    col_mean: NDArray[np.float64], col_var: NDArray[np.float64], scale: bool, lo: float,
    hi: float, mean_out: NDArray[np.float64], var_out: NDArray[np.float64],
    nb_out: NDArray[np.intp],
) -> int:  # fmt: skip
    """A whole prediction against all of R in one call: the room's level (``scale``:
    ``level_factor``), ``knn_neighbours`` of the room brought to it, ``knn_aggregate`` (the
    column statistics where there is no neighbour), scaled back. The number of neighbours.

    The same operations as the predictor's steps one by one, so the same bits."""
    f = level_factor(obs, col_mean, lo, hi, mean_out) if scale else 1.0
    o = obs if f == 1.0 else obs / f
    c = knn_neighbours(RT, full, o, k, min_overlap, shrink, typical_d2, exclude, nb_out)
    if c == 0:
        mean_out[:] = col_mean
        var_out[:] = col_var
    else:
        knn_aggregate(R, nb_out[:c], col_mean, col_var, mean_out, var_out)
    if f != 1.0:
        for m in range(mean_out.shape[0]):
            mean_out[m] = mean_out[m] * f
            var_out[m] = var_out[m] * f * f
    return c


@njit(cache=True, nogil=True)
def _insert(buf: NDArray[np.float64], nb_out: NDArray[np.intp], c: int, cap: int, key: float,
            q: int) -> int:  # fmt: skip
    """Put (key, q) into the sorted top ``cap`` of (distance, row) pairs; the new count."""
    if c < cap:
        pos = c
        c += 1
    elif key < buf[c - 1] or (key == buf[c - 1] and q < nb_out[c - 1]):
        pos = c - 1
    else:
        return c
    while pos > 0 and (buf[pos - 1] > key or (buf[pos - 1] == key and nb_out[pos - 1] > q)):
        buf[pos] = buf[pos - 1]
        nb_out[pos] = nb_out[pos - 1]
        pos -= 1
    buf[pos] = key
    nb_out[pos] = q
    return c


@njit(cache=True, nogil=True)
def _cell(x: float, v: float) -> tuple[float, float]:
    """A cell's squared difference from ``v`` and its count (0 and 0 when unrated)."""
    rated = x == x
    diff = x - v
    return ((diff * diff) if rated else 0.0), (1.0 if rated else 0.0)


@njit(cache=True, nogil=True, error_model="numpy")
def score_candidates(
    R: NDArray[np.float64], cand: NDArray[np.intp], obs: NDArray[np.float64], k: int,
    min_overlap: int, shrink: float, typical_d2: float, exclude: int, nb_out: NDArray[np.intp],
) -> int:  # fmt: skip
    """The k nearest valid candidates (nearest first, ties to the lower index); their count.

    The distance is the full scan's (``knn_neighbours``), summed over the machines in
    the same order, so a candidate's distance is bit for bit the one the scan gives it. Four
    candidates are summed side by side (independent additions, each in machine order).
    """
    S = np.empty(obs.shape[0], dtype=np.intp)
    measured = 0
    for m in range(obs.shape[0]):
        if not np.isnan(obs[m]):
            S[measured] = m
            measured += 1
    v = obs[S[:measured]]
    total = cand.shape[0]
    cap = min(k, total)
    buf = np.empty(max(cap, 1), dtype=np.float64)
    lim = max(min(min_overlap, measured), 1)
    prior = shrink * typical_d2
    d2 = np.zeros(4)
    n = np.zeros(4)
    rows = np.empty(4, dtype=np.intp)
    c = 0
    for a in range(0, total, 4):
        for t in range(4):
            rows[t] = cand[min(a + t, total - 1)]
            d2[t] = 0.0
            n[t] = 0.0
        for j in range(measured):
            m = S[j]
            vj = v[j]
            for t in range(4):
                e, w = _cell(R[rows[t], m], vj)
                d2[t] += e
                n[t] += w
        for t in range(min(4, total - a)):
            q = cand[a + t]
            if n[t] < lim or q == exclude:
                continue
            key = np.sqrt((d2[t] + prior) / (n[t] + shrink))
            if c == cap and (key > buf[c - 1] or (key == buf[c - 1] and q > nb_out[c - 1])):
                continue  # the cheap case inline: not among the best so far
            c = _insert(buf, nb_out, c, cap, key, q)
    return c


@njit(cache=True, nogil=True)
def _block_sum(a: NDArray[np.float64], lo: int, n: int) -> float:
    """numpy's sum of a block of at most 128 elements: eight running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r = a[lo : lo + 8].copy()
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return float(res)


@njit(cache=True, nogil=True)
def numpy_sum(a: NDArray[np.float64], n: int) -> float:
    """``np.sum(a[:n])`` bit for bit: numpy's pairwise sum of a contiguous float64 array (blocks
    of at most 128 elements, each half of a longer run rounded down to a multiple of 8), walked
    without recursion (a recursive kernel cannot be cached)."""
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    state = np.zeros(64, dtype=np.int64)
    vals = np.empty(64, dtype=np.float64)
    top, nv = 0, 0
    los[0], ns[0], state[0] = 0, n, 0
    while top >= 0:
        lo, k = los[top], ns[top]
        if k <= 128:
            vals[nv] = _block_sum(a, lo, k)
            nv += 1
            top -= 1
            continue
        half = k // 2
        half -= half % 8
        if state[top] == 0:
            state[top] = 1
            top += 1
            los[top], ns[top], state[top] = lo, half, 0
        elif state[top] == 1:
            state[top] = 2
            top += 1
            los[top], ns[top], state[top] = lo + half, k - half, 0
        else:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
            top -= 1
    return float(vals[0])


@njit(cache=True, nogil=True)
def measured_means(
    obs: NDArray[np.float64], col_mean: NDArray[np.float64], buf: NDArray[np.float64]
) -> tuple[float, float, int]:
    """``np.mean(obs[seen])``, ``col_mean[seen].mean()`` and the number seen (seen: not NaN)."""
    c = 0
    for m in range(obs.shape[0]):
        if obs[m] == obs[m]:
            buf[c] = obs[m]
            c += 1
    if c == 0:
        return np.nan, np.nan, 0
    own = numpy_sum(buf, c) / c
    c = 0
    for m in range(obs.shape[0]):
        if obs[m] == obs[m]:
            buf[c] = col_mean[m]
            c += 1
    return own, numpy_sum(buf, c) / c, c
