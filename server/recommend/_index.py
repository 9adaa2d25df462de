"""The kNN's approximate index for a large R: candidates from a low-rank embedding, scored exactly.

Every room of R (and the current room) is embedded by a ridge fit of its measured ratings,
centred on the column means, on the top ``dims`` principal directions of R (taken from a
sample of rows, the missing cells at the column mean): z = argmin sum over rated m of
(R[q, m] - mean_m - z . P_m)^2 + ridge |z|^2. The embedded rows are split into leaves of about
``leaf`` rows by a k-d tree (median splits on the widest coordinate). A query visits the leaves
in the order of the distance from its own embedding to each leaf's bounding box and takes their
rows until it has ``candidates`` of them; those, and only those, are scored with the exact
distance of ``knn`` (the same arithmetic, machine by machine, as the full scan of ``_kernels``),
and the k nearest valid ones, ties to the lower index, are the neighbours. The neighbours are
therefore the exact ones whenever the exact k are among the candidates: the recall of the exact
k is measured by ``fleetrec bench knn`` (docs/results/knn).

Every kernel runs without the GIL (``nogil``): a reload building an index on a thread of its own
leaves the request threads running.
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
POOL = 4
"""Rows gathered from the leaves per candidate kept: the best guesses of them are scored."""
"""Shares of the machines rated that cut R's rows into bands before the leaves."""


@njit(cache=True, nogil=True)
def _fit(
    x: NDArray[np.float64],
    seen: NDArray[np.bool_],
    mu: NDArray[np.float64],
    P: NDArray[np.float64],
    ridge: float,
    G: NDArray[np.float64],
    b: NDArray[np.float64],
    z_out: NDArray[np.float64],
) -> float:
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
    G = np.empty((p, p))
    b = np.empty(p)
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
    lo = np.empty(p)
    hi = np.empty(p)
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
def _estimate(n: float, d2z: float, spread: float, resid: float, prior: float, machines: int,
              shrink: float) -> float:  # fmt: skip
    """A row's squared distance guessed from the embedding (see ``gather_candidates``)."""
    n = max(n, 1.0)
    return (n * (d2z / machines + spread + resid) + prior) / (n + shrink)


@njit(cache=True, nogil=True)
def gather_candidates(
    z: NDArray[np.float64], spread: float, share: float, prior: float, shrink: float,
    box_lo: NDArray[np.float64], box_hi: NDArray[np.float64], leaf_n: NDArray[np.intp],
    leaf_resid: NDArray[np.float64], starts: NDArray[np.intp], machines: int, pool: int,
    out: NDArray[np.intp],
) -> int:  # fmt: skip
    """The positions (in leaf order) of the rows of the most promising leaves, about ``pool``
    of them; returns their count.

    A row's distance is guessed from the embedding: with n = ``share`` of its rated cells in
    common, the squared difference per machine is the embeddings' squared distance per machine
    plus the two fits' residuals (``spread``: the room's), so
    (n (|z - z_q|^2 / machines + spread + residual) + prior) / (n + shrink); a leaf's guess is
    the same with its box's distance, its most rated row and its smallest residual.
    """
    leaves, p = box_lo.shape
    d = np.empty(leaves)
    for g in range(leaves):
        s = 0.0
        for j in range(p):
            gap = max(box_lo[g, j] - z[j], 0.0, z[j] - box_hi[g, j])
            s += gap * gap
        d[g] = _estimate(leaf_n[g] * share, s, spread, leaf_resid[g], prior, machines, shrink)
    c = 0
    for g in np.argsort(d, kind="mergesort"):
        for i in range(starts[g], starts[g + 1]):
            out[c] = i
            c += 1
        if c >= pool:
            break
    return c


@njit(cache=True, nogil=True)
def guess_rows(
    pos: NDArray[np.intp], z: NDArray[np.float64], spread: float, share: float, prior: float,
    shrink: float, Zs: NDArray[np.float64], resid_s: NDArray[np.float64],
    count_s: NDArray[np.intp], machines: int, guess: NDArray[np.float64],
) -> None:  # fmt: skip
    """Each gathered row's guessed distance (``gather_candidates``' formula)."""
    p = z.shape[0]
    for t in range(pos.shape[0]):
        i = pos[t]
        s = 0.0
        for j in range(p):
            diff = Zs[i, j] - z[j]
            s += diff * diff
        guess[t] = _estimate(count_s[i] * share, s, spread, resid_s[i], prior, machines, shrink)


@dataclass(frozen=True, slots=True)
class KnnIndex:
    """The embedding's directions and the leaves of the embedded rows (see the module doc)."""

    candidates: int
    leaf: int
    mean: FloatArray
    directions: FloatArray
    ridge: float
    order: IntArray
    starts: IntArray
    box_lo: FloatArray
    box_hi: FloatArray
    leaf_n: IntArray
    """Each leaf's most rated cells of a row."""
    leaf_resid: FloatArray
    """Each leaf's smallest fit residual (mean square per cell) of a row."""
    Zs: FloatArray
    """The rows' embeddings, residuals and rated cells, in leaf order."""
    resid_s: FloatArray
    count_s: IntArray

    @classmethod
    def build(
        cls, R: FloatArray, column_mean: FloatArray, candidates: int, dims: int = 6,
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
        _, _, vt = np.linalg.svd(X, full_matrices=False)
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
        return cls(
            candidates, leaf, column_mean, P, ridge, order, starts[: n + 1].copy(),
            lo[:n].copy(), hi[:n].copy(), np.maximum.reduceat(count[order], first),
            np.minimum.reduceat(resid[order], first), Z[order], resid[order], count[order],
        )  # fmt: skip

    @property
    def nbytes(self) -> int:
        """Memory held by the index's arrays."""
        return sum(
            a.nbytes
            for a in (self.order, self.starts, self.box_lo, self.box_hi, self.leaf_n,
                      self.leaf_resid, self.Zs, self.resid_s, self.count_s)
        )  # fmt: skip

    def candidate_rows(self, obs: FloatArray, k: int, prior: float, shrink: float) -> IntArray:
        """The rows to score for ``obs`` (at least ``candidates`` and 4 k, unless R is smaller),
        in memory order; ``prior`` and ``shrink`` are the distance's (``knn``)."""
        p, machines = self.directions.shape
        z = np.empty(p)
        seen = ~np.isnan(obs)
        spread = _fit(obs, seen, self.mean, self.directions, self.ridge,
                      np.empty((p, p)), np.empty(p), z)  # fmt: skip
        want = max(self.candidates, 4 * k)
        pool = POOL * want
        out = np.empty(min(self.order.shape[0], pool + self.leaf), dtype=np.intp)
        share = float(seen.sum()) / machines
        c = gather_candidates(
            z, spread, share, prior, shrink, self.box_lo, self.box_hi, self.leaf_n,
            self.leaf_resid, self.starts, machines, pool, out,
        )  # fmt: skip
        pos = out[:c]
        if c > want:
            guess = np.empty(c)
            guess_rows(pos, z, spread, share, prior, shrink, self.Zs, self.resid_s,
                       self.count_s, machines, guess)  # fmt: skip
            pos = pos[np.argpartition(guess, want - 1)[:want]]
        return np.sort(self.order[pos])
