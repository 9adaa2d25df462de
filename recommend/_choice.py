"""numba kernels of a decision's arithmetic around the kNN: the Neo blend, the index and its argmax,
and the least-tried machines. ``recommend._decide_reference`` holds their plain numpy twins
(the arithmetic before these kernels, element for element the same operations, so the two give
the same bits: tests keep it so).

They read the room's history as ``RoomHistory`` keeps it (counts, means, variances) and run
without the GIL.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True, error_model="numpy")
def where_equal(values: NDArray[Any], v: Any, out: NDArray[np.intp]) -> int:
    """Write the indices where ``values`` equals ``v`` into ``out`` (in order); their number."""
    c = 0
    for m in range(values.shape[0]):
        if values[m] == v:
            out[c] = m
            c += 1
    return c


@njit(cache=True, nogil=True, error_model="numpy")
def least_tried(counts: NDArray[np.int64], out: NDArray[np.intp]) -> int:
    """Write the machines of the smallest count into ``out`` (in order); their number."""
    return where_equal(counts, counts.min(), out)


@njit(cache=True, nogil=True, error_model="numpy")
def neo_blend_into(
    mu_p: NDArray[np.float64], var_p: NDArray[np.float64], counts: NDArray[np.int64],
    means: NDArray[np.float64], variances: NDArray[np.float64], noise_floor: float,
    mu_out: NDArray[np.float64], var_out: NDArray[np.float64],
) -> None:  # fmt: skip
    """SPEC's minimum-variance blend of the prediction and the room's means, per machine.

    With n_m >= 2: s_m^2 = max(variance, noise_floor) / n_m, alpha = s_p^2 / (s_p^2 + s_m^2),
    mu_b = alpha mu_m + (1 - alpha) mu_p, s_b^2 = alpha^2 s_m^2 + (1 - alpha)^2 s_p^2; otherwise
    the prediction itself.
    """
    for m in range(mu_p.shape[0]):
        n = counts[m]
        if n >= 2:
            v = variances[m]
            s_m2 = (v if v >= noise_floor else noise_floor) / n
            s_p2 = var_p[m]
            alpha = s_p2 / (s_p2 + s_m2)
            beta = 1.0 - alpha
            mu_out[m] = alpha * means[m] + beta * mu_p[m]
            var_out[m] = alpha * alpha * s_m2 + beta * beta * s_p2
        else:
            mu_out[m] = mu_p[m]
            var_out[m] = var_p[m]


@njit(cache=True, nogil=True, error_model="numpy")
def max_ties(scores: NDArray[np.float64], ties: NDArray[np.intp]) -> int:
    """Write the machines of the largest score into ``ties`` (in order); their number, or 0 if
    a score is NaN."""
    best = -np.inf
    for m in range(scores.shape[0]):
        s = scores[m]
        if s != s:
            return 0
        best = max(best, s)
    return where_equal(scores, best, ties)


@njit(cache=True, nogil=True, error_model="numpy")
def index_ties(
    mean: NDArray[np.float64], var: NDArray[np.float64], counts: NDArray[np.int64],
    prior_count: int, c: float, two_log_t: float, ties: NDArray[np.intp],
) -> int:  # fmt: skip
    """The argmax of mean + sqrt(var) + c sqrt(two_log_t / (counts + prior_count)).

    Writes the machines of the largest index into ``ties`` (in order) and returns their number:
    0 if an index is NaN.
    """
    scores = np.empty(mean.shape[0])
    for m in range(mean.shape[0]):
        bonus = c * np.sqrt(two_log_t / float(counts[m] + prior_count))
        scores[m] = mean[m] + np.sqrt(var[m]) + bonus
    return max_ties(scores, ties)


@njit(cache=True, nogil=True, error_model="numpy")
def thompson_ties(
    mu_p: NDArray[np.float64], var_p: NDArray[np.float64], counts: NDArray[np.int64],
    means: NDArray[np.float64], variances: NDArray[np.float64], noise_floor: float,
    z: NDArray[np.float64], mu_out: NDArray[np.float64], sd_out: NDArray[np.float64],
    score_out: NDArray[np.float64], ties: NDArray[np.intp],
) -> int:  # fmt: skip
    """The argmax of mu_b + s_b z over the Neo blend (mu_b, s_b^2) of the prediction and the
    room's means, ``z`` one standard normal draw per machine. Writes mu_b, s_b and the scores,
    the machines of the largest score into ``ties`` (in order) and returns their number: 0 if a
    score is NaN.
    """
    neo_blend_into(mu_p, var_p, counts, means, variances, noise_floor, mu_out, sd_out)
    for m in range(mu_out.shape[0]):
        sd_out[m] = np.sqrt(sd_out[m])
        score_out[m] = mu_out[m] + sd_out[m] * z[m]
    return max_ties(score_out, ties)
