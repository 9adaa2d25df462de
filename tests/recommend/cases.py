"""The small worked example the strategy tests share."""

from __future__ import annotations

import math

import numpy as np

from recommend import KnnPredictor

# 4 rooms x 3 machines. Column means 0.5, 0.5, 0.5; column variances (ddof=1):
# m0: (0.09 + 0.01 + 0.01 + 0.09) / 3 = 0.2/3, m1: (0 + 0.04 + 0.04 + 0) / 3 = 0.08/3, m2: 0.2/3.
R = np.array(
    [
        [0.2, 0.5, 0.6],
        [0.4, 0.7, 0.2],
        [0.6, 0.3, 0.4],
        [0.8, 0.5, 0.8],
    ]
)
# Case A: m0 once (0.3), m1 three times (0.40, 0.44, 0.42: mean 0.42, sample var 0.0004),
# m2 twice (0.1, 0.3: mean 0.2, sample var 0.02). total 6, so t = 7; n = 1 + counts = [2, 4, 3].
# obs = [0.3, 0.42, 0.2]. RMS distances: q0 (0.1, 0.08, 0.4) -> sqrt(0.1764/3) = 0.2425,
# q1 (0.1, 0.28, 0) -> 0.1717, q2 (0.3, 0.12, 0.2) -> 0.2194, q3 -> 0.4533. k=2: q1, q2.
# Prediction: m0 (0.4, 0.6) -> 0.5, var 0.02; m1 (0.7, 0.3) -> 0.5, 0.08;
# m2 (0.2, 0.4) -> 0.3, 0.02.
CASE_A = [(0, 0.3), (1, 0.40), (1, 0.44), (1, 0.42), (2, 0.1), (2, 0.3)]
LN7 = math.log(7.0)


def predictor() -> KnnPredictor:
    """The kNN predictor over R with k = 2."""
    return KnnPredictor(R, k=2)
