"""The kNN's approximate index for a large R: candidates from a low-rank embedding, scored exactly.

Every room of R (and the current room) is embedded by a ridge fit of its measured ratings,
centred on the column means, on the top ``dims`` principal directions of R (taken from a
sample of rows, the missing cells at the column mean; by default those whose singular value is
more than ``SIGNAL`` times the median one, 2 to ``MAX_DIMS``): z = argmin sum over rated m of
(R[q, m] - mean_m - z . P_m)^2 + ridge |z|^2. The rows are cut into bands by the share of the
machines they rated, and each band into leaves of at most ``leaf`` rows by a k-d tree (median
splits on the widest coordinate). A query:

1. takes the leaves of the smallest guessed distance from its embedding to their boxes until
   it has ``candidates`` rows (the pool);
2. screens the pool by a guess of each row's distance: the distance of ``knn`` itself, in
   float32, over the row's ratings stored as bytes (the index keeps R's rows in leaf order, one
   byte a cell, so a leaf's rows are read one after another);
3. scores the ``max(EXACT_PER_K k, candidates / EXACT_SHARE)`` rows of the best guesses with the
   exact float64 distance of ``knn`` (the same arithmetic, machine by machine, as the full scan
   of ``_kernels``); the k nearest valid ones, ties to the lower index, are the neighbours.

The neighbours are the exact ones whenever the exact k are among the rows scored: the recall
of the exact k is measured by ``fleetrec bench knn`` (docs/results/knn). Every kernel runs
without the GIL (``nogil``): a reload building an index on a thread leaves requests running.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

SAMPLE_ROWS = 20_000
"""Rows of R (evenly spaced) whose principal directions span the embedding."""
BANDS = (0.5, 0.95)
"""Shares of the machines rated that cut R's rows into bands before the leaves."""
SIGNAL, MAX_DIMS = 2.0, 8
"""The default directions (module doc): more, mostly noise, blur the leaves (docs/results/knn)."""
EXACT_PER_K, EXACT_SHARE = 10, 64
"""Rows scored exactly: the best guesses, max(EXACT_PER_K k, candidates / EXACT_SHARE)."""
DENSE = 8
"""The screen runs over all machines (vectorised) if the room measured 1 / DENSE of them."""


@njit(cache=True, nogil=True)
def _fit(
    x: NDArray[np.float64], seen: NDArray[np.bool_], mu: NDArray[np.float64],
    P: NDArray[np.float64], ridge: float, G: NDArray[np.float64], b: NDArray[np.float64],
    z_out: NDArray[np.float64],
) -> float:  # fmt: skip
    """Ridge fit of one row's measured cells on the directions P (dims, machines), by Cholesky.

    Returns the mean squared residual of the fit over those cells (0 if none).
    """
    p = P.shape[0]
    for i in range(p):
        b[i] = 0.0
        for j in range(p):
            G[i, j] = ridge if i == j else 0.0
    for m in range(x.shape[0]):
        if not seen[m]:
            continue
        d = x[m] - mu[m]
        for i in range(p):
            pim = P[i, m]
            b[i] += pim * d
            for j in range(i + 1):
                G[i, j] += pim * P[j, m]
    for i in range(p):  # G = L L^T in place (lower triangle), then two triangular solves
        for j in range(i + 1):
            s = G[i, j]
            for t in range(j):
                s -= G[i, t] * G[j, t]
            G[i, j] = np.sqrt(s) if i == j else s / G[j, j]
    for i in range(p):
        s = b[i]
        for t in range(i):
            s -= G[i, t] * z_out[t]
        z_out[i] = s / G[i, i]
    for i in range(p - 1, -1, -1):
        s = z_out[i]
        for t in range(i + 1, p):
            s -= G[t, i] * z_out[t]
        z_out[i] = s / G[i, i]
    ss = 0.0
    n = 0
    for m in range(x.shape[0]):
        if seen[m]:
            r = x[m] - mu[m]
            for i in range(p):
                r -= z_out[i] * P[i, m]
            ss += r * r
            n += 1
    return ss / n if n > 0 else 0.0


@njit(cache=True, nogil=True)
def embed_rows(
    R: NDArray[np.float64], mu: NDArray[np.float64], P: NDArray[np.float64], ridge: float,
    Z_out: NDArray[np.float64], resid_out: NDArray[np.float64], count_out: NDArray[np.intp],
) -> None:  # fmt: skip
    """Each row's embedding (rooms, dims), fit residual and rated cells (NaN: unrated)."""
    p = P.shape[0]
    G, b = np.empty((p, p)), np.empty(p)
    seen = np.empty(R.shape[1], dtype=np.bool_)
    for q in range(R.shape[0]):
        row = R[q]
        c = 0
        for m in range(row.shape[0]):
            seen[m] = not np.isnan(row[m])
            c += seen[m]
        resid_out[q] = _fit(row, seen, mu, P, ridge, G, b, Z_out[q])
        count_out[q] = c


@njit(cache=True, nogil=True)
def kd_leaves(
    Z: NDArray[np.float64], leaf: int, order: NDArray[np.intp], starts: NDArray[np.intp],
    box_lo: NDArray[np.float64], box_hi: NDArray[np.float64],
) -> int:  # fmt: skip
    """Split the rows ``order`` holds into leaves of at most ``leaf`` rows by median splits on
    the widest axis of their embeddings Z. ``order`` is rearranged leaf by leaf, ``starts``
    gets each leaf's first position (and the end), ``box_lo``/``box_hi`` each leaf's bounding
    box; returns the number of leaves.
    """
    n, p = order.shape[0], Z.shape[1]
    stack = np.empty((2 * 64, 2), dtype=np.intp)
    stack[0, 0], stack[0, 1] = 0, n
    top = 1
    leaves = 0
    lo, hi = np.empty(p), np.empty(p)
    while top > 0:
        top -= 1
        a, e = stack[top, 0], stack[top, 1]
        for j in range(p):
            lo[j], hi[j] = np.inf, -np.inf
        for i in range(a, e):
            for j in range(p):
                v = Z[order[i], j]
                lo[j] = min(lo[j], v)
                hi[j] = max(hi[j], v)
        if e - a <= leaf:
            box_lo[leaves] = lo
            box_hi[leaves] = hi
            starts[leaves] = a
            leaves += 1
            continue
        axis = 0
        for j in range(1, p):
            if hi[j] - lo[j] > hi[axis] - lo[axis]:
                axis = j
        seg = order[a:e].copy()
        vals = np.empty(e - a)
        for i in range(e - a):
            vals[i] = Z[seg[i], axis]
        srt = np.argsort(vals, kind="mergesort")
        for i in range(e - a):
            order[a + i] = seg[srt[i]]
        h = a + (e - a) // 2
        stack[top, 0], stack[top, 1] = h, e  # the upper half is popped second: leaves in order
        stack[top + 1, 0], stack[top + 1, 1] = a, h
        top += 2
    starts[leaves] = n
    return leaves


@njit(cache=True, nogil=True)
def pick_leaves(
    z: NDArray[np.float64], spread: float, share: float, prior: float, shrink: float,
    box_lo: NDArray[np.float64], box_hi: NDArray[np.float64], leaf_n: NDArray[np.intp],
    leaf_resid: NDArray[np.float64], starts: NDArray[np.intp], machines: int, pool: int,
    out: NDArray[np.intp],
) -> int:  # fmt: skip
    """The positions (in leaf order, ascending) of the rows of the most promising leaves, at
    least ``pool`` of them (or all); returns their count.

    A leaf's distance is guessed from the embedding: with n = ``share`` of the most rated cells
    of its rows in common, the squared difference per machine is the squared distance from the
    room's embedding to the leaf's box per machine plus the two fits' residuals (``spread``:
    the room's; the leaf's smallest), so (n (gap^2 / machines + spread + residual) + prior) /
    (n + shrink). The leaves of the smallest guesses are taken (a selection, not a sort: their
    rows are then read in memory order).
    """
    leaves, p = box_lo.shape
    d = np.empty(leaves)
    for g in range(leaves):
        s = 0.0
        for j in range(p):
            gap = max(box_lo[g, j] - z[j], 0.0, z[j] - box_hi[g, j])
            s += gap * gap
        n = max(leaf_n[g] * share, 1.0)
        d[g] = (n * (s / machines + spread + leaf_resid[g]) + prior) / (n + shrink)
    rows = starts[leaves]
    want = min(leaves, pool * leaves // max(rows, 1) + 1)
    sel = np.sort(np.argpartition(d, want - 1)[:want])
    c = 0
    for g in sel:
        c += starts[g + 1] - starts[g]
    if c < pool and want < leaves:  # smaller leaves than the average: take them in order
        sel = np.argsort(d, kind="mergesort")
        c = 0
        for t in range(leaves):
            c += starts[sel[t] + 1] - starts[sel[t]]
            if c >= pool:
                sel = np.sort(sel[: t + 1])
                break
    c = 0
    for g in sel:
        for i in range(starts[g], starts[g + 1]):
            out[c] = i
            c += 1
    return c


@njit(cache=True, nogil=True)
def quantize_rows(
    R: NDArray[np.float64], order: NDArray[np.intp], lo: float, step: float,
    codes: NDArray[np.uint8],
) -> None:  # fmt: skip
    """R's rows in ``order``, each cell as a byte: 0 unrated, else 1 + round((x - lo) / step)."""
    for i in range(order.shape[0]):
        row = R[order[i]]
        for m in range(row.shape[0]):
            x = row[m]
            codes[i, m] = 0 if np.isnan(x) else np.uint8(1.0 + np.rint((x - lo) / step))


UNFIT = np.float32(3e38)  # the guess of a row that shares too few machines with the room


@njit(cache=True, nogil=True, fastmath=True)
def screen_dense(
    codes: NDArray[np.uint8], pos: NDArray[np.intp], o: NDArray[np.float32],
    w: NDArray[np.float32], lo: float, step: float, prior: float, shrink: float, lim: float,
    key: NDArray[np.float32],
) -> None:  # fmt: skip
    """Each row's guess of the squared distance, from its bytes, over every machine (``w``: 1
    where the room measured, ``o`` its values there, 0 elsewhere), in float32. Fast math (the
    sums reordered, so that the loop vectorises): every input is finite."""
    a, b = np.float32(lo - step), np.float32(step)
    for t in range(pos.shape[0]):
        r = codes[pos[t]]
        s, n = np.float32(0.0), np.float32(0.0)
        for m in range(r.shape[0]):
            c = np.float32(r[m])
            wr = w[m] * min(c, np.float32(1.0))  # 0 where unrated
            d = o[m] - (c * b + a)
            s += wr * d * d
            n += wr
        key[t] = (s + prior) / (n + shrink) if n >= lim else UNFIT


@njit(cache=True, nogil=True, fastmath=True)
def screen_sparse(
    codes: NDArray[np.uint8], pos: NDArray[np.intp], cols: NDArray[np.intp],
    v: NDArray[np.float32], lo: float, step: float, prior: float, shrink: float, lim: float,
    key: NDArray[np.float32],
) -> None:  # fmt: skip
    """``screen_dense``'s guess over the measured machines ``cols`` (values ``v``) only."""
    a, b = np.float32(lo - step), np.float32(step)
    for t in range(pos.shape[0]):
        r = codes[pos[t]]
        s, n = np.float32(0.0), np.float32(0.0)
        for j in range(cols.shape[0]):
            c = r[cols[j]]
            if c > 0:
                d = v[j] - (np.float32(c) * b + a)
                s += d * d
                n += np.float32(1.0)
        key[t] = (s + prior) / (n + shrink) if n >= lim else UNFIT


@dataclass(frozen=True, slots=True)
class KnnIndex:
    """The embedding's directions, the leaves and R's rows as bytes (see the module doc)."""

    candidates: int
    leaf: int
    mean: FloatArray
    directions: FloatArray
    ridge: float
    order: IntArray
    """R's rows in leaf order."""
    starts: IntArray
    box_lo: FloatArray
    box_hi: FloatArray
    leaf_n: IntArray
    """Each leaf's most rated cells of a row."""
    leaf_resid: FloatArray
    """Each leaf's smallest fit residual (mean square per cell) of a row."""
    codes: NDArray[np.uint8]
    """R's rows in leaf order, a cell x as 1 + round((x - code_lo) / code_step), 0 unrated."""
    code_lo: float
    code_step: float

    @classmethod
    def build(
        cls, R: FloatArray, column_mean: FloatArray, candidates: int, dims: int | None = None,
        leaf: int = 128, ridge: float = 1e-2,
    ) -> KnnIndex:  # fmt: skip
        """The index over R (rooms, machines; NaN where unrated) with the given column means.

        The rows are first cut into bands by the share of the machines they rated (``BANDS``),
        then each band into leaves, so that a leaf's rows share about as many machines.
        """
        rooms, machines = R.shape
        step = max(1, rooms // SAMPLE_ROWS)
        sample = R[::step]
        X = np.where(np.isnan(sample), 0.0, sample - column_mean)
        _, sv, vt = np.linalg.svd(X, full_matrices=False)
        if dims is None:  # the directions standing out of the noise's
            dims = int(np.clip((sv > SIGNAL * np.median(sv)).sum(), 2, MAX_DIMS))
        P = np.ascontiguousarray(vt[: min(dims, machines, sample.shape[0])])
        Z = np.empty((rooms, P.shape[0]))
        resid = np.empty(rooms)
        count = np.empty(rooms, dtype=np.intp)
        embed_rows(R, column_mean, P, ridge, Z, resid, count)
        order = np.argsort(count, kind="stable").astype(np.intp)
        most = 2 * (rooms // max(1, leaf // 2)) + 2 + 2 * len(BANDS)
        starts = np.empty(most + 1, dtype=np.intp)
        lo = np.empty((most, P.shape[0]))
        hi = np.empty((most, P.shape[0]))
        n = 0
        cuts = np.searchsorted(count[order], [0, *(b * machines for b in BANDS), machines + 1])
        for a, e in itertools.pairwise(cuts):
            if e > a:
                got = kd_leaves(Z, leaf, order[a:e], starts[n:], lo[n:], hi[n:])
                starts[n : n + got] += a
                n += got
        starts[n] = rooms
        first = starts[:n]
        lo_r, hi_r = float(np.fmin.reduce(R, axis=None)), float(np.fmax.reduce(R, axis=None))
        c_lo, c_step = (0.0, 1.0) if np.isnan(lo_r) else (lo_r, max(hi_r - lo_r, 1e-12) / 254)
        codes = np.empty((rooms, machines), dtype=np.uint8)
        quantize_rows(R, order, c_lo, c_step, codes)
        return cls(
            candidates, leaf, column_mean, P, ridge, order, starts[: n + 1].copy(),
            lo[:n].copy(), hi[:n].copy(), np.maximum.reduceat(count[order], first),
            np.minimum.reduceat(resid[order], first), codes, c_lo, c_step,
        )  # fmt: skip

    @property
    def nbytes(self) -> int:
        """Memory held by the index's arrays."""
        return sum(a.nbytes for a in (self.order, self.starts, self.box_lo, self.box_hi,
                                      self.leaf_n, self.leaf_resid, self.codes))  # fmt: skip

    def scored(self, k: int) -> int:
        """How many rows of the pool are scored exactly for ``k`` neighbours."""
        return max(EXACT_PER_K * k, self.candidates // EXACT_SHARE)

    def candidate_rows(
        self, obs: FloatArray, k: int, min_overlap: int, prior: float, shrink: float
    ) -> IntArray:
        """The rows to score exactly for ``obs`` (``scored(k)`` of the pool, or all of a
        smaller one), in memory order; ``min_overlap``, ``prior``, ``shrink``: ``knn``'s."""
        pos, want = self.pool(obs, k, prior, shrink), self.scored(k)
        if pos.shape[0] > want:
            key = self.screen(obs, pos, min_overlap, prior, shrink)
            pos = pos[np.argpartition(key, want - 1)[:want]]
        return np.sort(self.order[pos])

    def pool(self, obs: FloatArray, k: int, prior: float, shrink: float) -> IntArray:
        """The leaf positions of the rows of the leaves ``pick_leaves`` takes for ``obs``."""
        p, machines = self.directions.shape
        z = np.empty(p)
        seen = ~np.isnan(obs)
        spread = _fit(obs, seen, self.mean, self.directions, self.ridge,
                      np.empty((p, p)), np.empty(p), z)  # fmt: skip
        rooms, leaves = self.order.shape[0], self.box_lo.shape[0]
        pool = max(self.candidates, 4 * k)  # pick_leaves takes fewer than this bound of rows:
        out = np.empty(min(rooms, (pool * leaves // rooms + 1) * self.leaf + pool), dtype=np.intp)
        c = pick_leaves(z, spread, float(seen.sum()) / machines, prior, shrink, self.box_lo,
                        self.box_hi, self.leaf_n, self.leaf_resid, self.starts, machines, pool,
                        out)  # fmt: skip
        return out[:c]

    def screen(
        self, obs: FloatArray, pos: IntArray, min_overlap: int, prior: float, shrink: float
    ) -> NDArray[np.float32]:
        """The guessed squared distance (float32, from the bytes) of the rows at leaf positions
        ``pos``; a row sharing fewer than min(min_overlap, measured) machines gets ``UNFIT``."""
        seen = ~np.isnan(obs)
        measured = int(seen.sum())
        lim = float(max(min(min_overlap, measured), 1))
        key = np.empty(pos.shape[0], dtype=np.float32)
        args = (self.code_lo, self.code_step, prior, shrink, lim, key)
        if measured * DENSE >= obs.shape[0]:
            w = seen.astype(np.float32)
            screen_dense(self.codes, pos, np.where(seen, obs, 0.0).astype(np.float32), w, *args)
        else:
            cols = np.flatnonzero(seen).astype(np.intp)
            screen_sparse(self.codes, pos, cols, obs[cols].astype(np.float32), *args)
        return key
