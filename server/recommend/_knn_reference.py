"""The kNN predictor's slow, obviously-correct Python twin: the tests compare the kernels with it.

It follows the definitions of ``knn``'s module doc loop by loop, without room scaling.
"""

from __future__ import annotations

import numpy as np

from server.recommend.knn import UNKNOWN_MEAN, UNKNOWN_VAR, FloatArray, Prediction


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
    seen = [m for m in range(machines) if not np.isnan(obs[m])]

    def col_stats(m: int) -> tuple[float, float]:
        vals = [float(R[q, m]) for q in range(rooms) if not np.isnan(R[q, m])]
        mu = sum(vals) / len(vals) if vals else UNKNOWN_MEAN
        if len(vals) < 2:
            return mu, UNKNOWN_VAR
        return mu, sum((v - mu) ** 2 for v in vals) / (len(vals) - 1)

    variances = [col_stats(m) for m in range(machines)]
    rated = [m for m in range(machines) if sum(not np.isnan(R[q, m]) for q in range(rooms)) >= 2]
    d0 = 2.0 * sum(variances[m][1] for m in rated) / len(rated) if rated else 0.0
    scored: list[tuple[float, int]] = []
    for q in range(rooms):
        common = [m for m in seen if not np.isnan(R[q, m])]
        if len(common) < max(min(min_overlap, len(seen)), 1) or q == exclude:
            continue
        total = 0.0
        for m in common:
            total += (float(R[q, m]) - float(obs[m])) ** 2
        scored.append((float(np.sqrt((total + shrink * d0) / (len(common) + shrink))), q))
    scored.sort()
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
