"""``mixture``: the Neo-Bandit on a mixture of two predictions, the kNN's and the Gaussian's.

Idea: the kNN prediction (Alg. 1) reads the room's neighbours, so it follows clusters and
non-linear structure of R, but it is noisy and slow to sharpen early; the correlated Gaussian
posterior (``gaussian``) lets every measurement inform every machine through the covariance of
R and is sharp after a few trials, but it is over-confident where R is not one Gaussian. Mixing
the two predictions, mu_p = w mu_g + (1 - w) mu_k and s_p^2 the variance of that two-component
mixture (w s_g^2 + (1 - w) s_k^2 + w (1 - w) (mu_g - mu_k)^2), keeps the spread wherever they
disagree; the Neo blend with the room's own measurements (``base.neo_blend``) and its index
(mu_b + s_b + bonus) then choose, as in Alg. 4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from server.recommend.base import Strategy, argmax_random, bonus, neo_blend
from server.recommend.gaussian import CorrelatedGaussian, GaussianParams
from server.recommend.knn import KnnPredictor
from server.recommend.state import Choice, RoomHistory


@dataclass(frozen=True, slots=True)
class MixtureParams(GaussianParams):
    """GaussianParams, and weight: the Gaussian posterior's share of the prediction."""

    weight: float = 0.5

    def check(self) -> None:
        """weight in [0, 1], and the Gaussian's checks."""
        GaussianParams.check(self)
        if not 0.0 <= self.weight <= 1.0:
            raise ValueError(f"weight must be in [0, 1], got {self.weight}")


class KnnGaussianMixture(Strategy[MixtureParams]):
    """Neo-Bandit on the mixture of the kNN and Gaussian predictions (see the module doc)."""

    name = "mixture"
    params_type = MixtureParams
    needs_predictor = True

    def __init__(
        self, params: MixtureParams | None = None, predictor: KnnPredictor | None = None
    ) -> None:
        super().__init__(params, predictor)
        p = self.params
        gp = GaussianParams(c=p.c, noise_floor=p.noise_floor, rating_noise_var=p.rating_noise_var)
        self.gaussian = CorrelatedGaussian(gp, predictor)

    def prediction(self, history: RoomHistory) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance of the two-component mixture of predictions."""
        knn = self._knn(history)
        mu_g, var_g = self.gaussian.posterior(history)
        w = self.params.weight
        mean = w * mu_g + (1.0 - w) * knn.mean
        var = w * var_g + (1.0 - w) * knn.var + w * (1.0 - w) * (mu_g - knn.mean) ** 2
        return mean, var

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """argmax of mu_b + s_b + bonus on the blended mixture."""
        mu_p, var_p = self.prediction(history)
        mu_b, var_b = neo_blend(mu_p, var_p, history, self.params.noise_floor)
        s_b = np.sqrt(var_b)
        scores = mu_b + s_b + bonus(self.params.c, history.total + 1, history.counts + 1)
        arm = argmax_random(scores, rng)
        return Choice(arm, float(scores[arm]), float(mu_b[arm]), float(s_b[arm]))
