"""The kNN predictor's slow, obviously-correct Python twin: the tests compare the kernels with it.

It follows the definitions of ``knn``'s module doc loop by loop, without room scaling.
"""

from __future__ import annotations

import numpy as np

from recommend.knn import UNKNOWN_MEAN, UNKNOWN_VAR, FloatArray, Prediction


def distances_reference(
    R: FloatArray, obs: FloatArray, min_overlap: int, prior: float, shrink: float,
    exclude: int = -1, rows: list[int] | None = None,
) -> list[tuple[float, int]]:  # fmt: skip
    """(distance, row) of every valid row (of ``rows``, if given), ``prior`` = shrink * D0."""
    seen = [m for m in range(R.shape[1]) if not np.isnan(obs[m])]
    scored: list[tuple[float, int]] = []
    for q in range(R.shape[0]) if rows is None else rows:
        common = [m for m in seen if not np.isnan(R[q, m])]
        if len(common) < max(min(min_overlap, len(seen)), 1) or q == exclude:
            continue
        total = 0.0
        for m in common:
            total += (float(R[q, m]) - float(obs[m])) ** 2
        scored.append((float(np.sqrt((total + prior) / (len(common) + shrink))), q))
    return scored


def predict_reference(
    R: FloatArray,
    obs: FloatArray,
    k: int,
    min_overlap: int = 1,
    shrink: float = 0.0,
    exclude: int = -1,
) -> Prediction:
    """What ``knn.predict`` gives (without room scaling), in Python loops."""
    rooms, machines = R.shape

    def col_stats(m: int) -> tuple[float, float]:
        vals = [float(R[q, m]) for q in range(rooms) if not np.isnan(R[q, m])]
        mu = sum(vals) / len(vals) if vals else UNKNOWN_MEAN
        if len(vals) < 2:
            return mu, UNKNOWN_VAR
        return mu, sum((v - mu) ** 2 for v in vals) / (len(vals) - 1)

    variances = [col_stats(m) for m in range(machines)]
    rated = [m for m in range(machines) if sum(not np.isnan(R[q, m]) for q in range(rooms)) >= 2]
    d0 = 2.0 * sum(variances[m][1] for m in rated) / len(rated) if rated else 0.0
    scored = sorted(distances_reference(R, obs, min_overlap, shrink * d0, shrink, exclude))
    nb = [q for _, q in scored[:k]]
    mean = np.empty(machines)
    var = np.empty(machines)
    for m in range(machines):
        col_mu, col_var = variances[m]
        vals = [float(R[q, m]) for q in nb if not np.isnan(R[q, m])]
        mu = sum(vals) / len(vals) if vals else col_mu
        mean[m] = mu
        var[m] = sum((v - mu) ** 2 for v in vals) / (len(vals) - 1) if len(vals) > 1 else col_var
    return Prediction(mean, var, np.array(nb, dtype=np.intp))
