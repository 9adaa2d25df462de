"""``ucb``: the UCB bandit on the room's own measurements (SPEC "The strategies", 2; Alg. 2)."""

from __future__ import annotations

import numpy as np

from recommend._params import ExplorationParams
from recommend.base import Choice, IndexStrategy, least_tried_arm
from recommend.history import RoomHistory
from recommend.knn import FloatArray


class Ucb(IndexStrategy[ExplorationParams]):
    """UCB bandit (Alg. 2): every machine once (random order), then argmax mu + sigma + bonus.

    mu, sigma: the sample mean and sample deviation (ddof=1; 0 when n_m = 1) of the machine's
    coverages on this room; n_m = times chosen. Picks of the first round have score 0.0.
    """

    name = "ucb"
    params_type = ExplorationParams
    prior_count = 0

    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """The room's sample means and variances (0 for a machine measured once)."""
        return history.means, np.where(history.counts >= 2, history.variances, 0.0)

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """An untried machine if there is one, else the UCB argmax."""
        if history.measured < history.n_machines:  # some untried: they are the least tried
            return Choice(least_tried_arm(history, rng), 0.0)
        return super().choose(history, rng)
