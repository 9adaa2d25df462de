"""``recommender``: the recommender bandit on the kNN prediction (SPEC "The strategies", 3)."""

from __future__ import annotations

from recommend._params import ExplorationParams
from recommend.base import IndexStrategy
from recommend.history import RoomHistory
from recommend.knn import FloatArray


class Recommender(IndexStrategy[ExplorationParams]):
    """Recommender bandit (Alg. 3): argmax PredCoverage + sqrt(PredVariance) + bonus.

    The prediction is the kNN one from the room's measured means (C); n_m = 1 + times chosen.
    """

    name = "recommender"
    params_type = ExplorationParams
    needs_predictor = True

    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """The kNN prediction."""
        pred = self._knn(history)
        return pred.mean, pred.var
