"""``mixture``: the Neo-Bandit on a mixture of two predictions, the kNN's and the Gaussian's.

Idea: the kNN prediction (Alg. 1) reads the room's neighbours, so it follows clusters and
non-linear structure of R, but it is noisy and slow to sharpen early; the correlated Gaussian
posterior (``gaussian``) lets every measurement inform every machine through the covariance of
R and is sharp after a few trials, but it is over-confident where R is not one Gaussian. Mixing
the two predictions, mu_p = w mu_g + (1 - w) mu_k and s_p^2 the variance of that two-component
mixture (w s_g^2 + (1 - w) s_k^2 + w (1 - w) (mu_g - mu_k)^2), keeps the spread wherever they
disagree; the Neo blend with the room's own measurements (``neo_blend``) and its index
(mu_b + s_b + bonus) then choose, as in Alg. 4.
"""

from __future__ import annotations

from pydantic.dataclasses import dataclass

from recommend._gaussian import CorrelatedGaussian, GaussianParams
from recommend._neo import neo_blend
from recommend._params import PARAMS_CONFIG, Share
from recommend.base import IndexStrategy
from recommend.history import RoomHistory
from recommend.knn import FloatArray, KnnPredictor


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class MixtureParams(GaussianParams):
    """GaussianParams, and weight: the Gaussian posterior's share of the prediction."""

    weight: Share = 0.5


class KnnGaussianMixture(IndexStrategy[MixtureParams]):
    """Neo-Bandit on the mixture of the kNN and Gaussian predictions (see the module doc)."""

    name = "mixture"
    params_type = MixtureParams
    needs_predictor = True

    def prepare(self, predictor: KnnPredictor) -> None:
        """The Gaussian posterior of the same parameters."""
        p = self.params
        gp = GaussianParams(c=p.c, noise_floor=p.noise_floor, rating_noise_var=p.rating_noise_var)
        self.gaussian = CorrelatedGaussian(gp, predictor)

    def prediction(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """Mean and variance of the two-component mixture of predictions."""
        knn = self._knn(history)
        mu_g, var_g = self.gaussian.estimate(history)
        w = self.params.weight
        mean = w * mu_g + (1.0 - w) * knn.mean
        var = w * var_g + (1.0 - w) * knn.var + w * (1.0 - w) * (mu_g - knn.mean) ** 2
        return mean, var

    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """The Neo blend (mu_b, s_b^2) of the mixture and the room's measurements."""
        mu_p, var_p = self.prediction(history)
        return neo_blend(mu_p, var_p, history, self.params.noise_floor)
