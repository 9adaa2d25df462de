"""``neo``: the Neo-Bandit (SPEC "The strategies", 4; Alg. 4), and its blend others build on."""

from __future__ import annotations

import numpy as np
from pydantic.dataclasses import dataclass

from recommend._choice import neo_blend_into
from recommend._params import PARAMS_CONFIG, ExplorationParams, RunVariance
from recommend.base import IndexStrategy
from recommend.history import RoomHistory
from recommend.knn import FloatArray


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class NeoParams(ExplorationParams):
    """c, and the floor under the variance of one run (SPEC "Noise"; default 0.01 = sd 0.1)."""

    noise_floor: RunVariance = 0.01


def neo_blend(
    mu_p: FloatArray, var_p: FloatArray, history: RoomHistory, noise_floor: float
) -> tuple[FloatArray, FloatArray]:
    """SPEC's minimum-variance blend (mu_b, s_b^2) of the prediction and the room's measurements.

    With n_m >= 2: s_m^2 = max(sample variance, noise_floor) / n_m, alpha = s_p^2/(s_p^2+s_m^2),
    mu_b = alpha mu_m + (1-alpha) mu_p, s_b^2 = alpha^2 s_m^2 + (1-alpha)^2 s_p^2; otherwise the
    prediction itself. One kernel (``_choice.neo_blend_into``).
    """
    mu_b = np.empty(mu_p.shape[0])
    var_b = np.empty(mu_p.shape[0])
    neo_blend_into(
        mu_p, var_p, history.counts, history.means, history.variances, noise_floor, mu_b, var_b
    )
    return mu_b, var_b


class Neo(IndexStrategy[NeoParams]):
    """Neo-Bandit (Alg. 4): argmax BestEstUppBound + bonus, n_m = 1 + times chosen.

    BestEstUppBound = mu_b + s_b, the ``neo_blend`` of the kNN prediction (from the room's means,
    as in Alg. 3) and the room's own measurements. The Choice reports mu_b, s_b.
    """

    name = "neo"
    params_type = NeoParams
    needs_predictor = True

    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """The blend (mu_b, s_b^2) of the kNN prediction and the room's measurements."""
        pred = self._knn(history)
        return neo_blend(pred.mean, pred.var, history, self.params.noise_floor)
