"""The paper's four strategies (SPEC "The strategies", Alg. 2-4), our own, and their registry.

Every strategy has the interface of ``base.Strategy``: built from frozen parameters (and the
kNN predictor if it needs one), ``choose(history, rng) -> Choice``, no state between calls.
``STRATEGIES`` maps each name to its class; ``make_strategy(name, predictor, **params)`` builds
one. Our own strategies, each documented in its module: ``thompson`` (Thompson sampling on the
Neo blend; worse than ``neo``), ``latent`` (a posterior over which training rooms this room
resembles; on a par with ``neo``) and ``gaussian`` (a correlated-arms Gaussian posterior; a
quarter to a third below ``neo``'s regret on low-rank rating matrices, twice it on clustered
ones). Which wins on the real database is for the experiment on training rooms to say.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from server.recommend.base import (
    ExplorationParams,
    NeoParams,
    NoParams,
    Strategy,
    argmax_random,
    bonus,
    neo_blend,
    uniform_among,
)
from server.recommend.gaussian import CorrelatedGaussian
from server.recommend.knn import KnnPredictor
from server.recommend.latent import LatentRoom
from server.recommend.mixture import KnnGaussianMixture
from server.recommend.state import Choice, RoomHistory
from server.recommend.thompson import ThompsonNeo


class RandomSearch(Strategy[NoParams]):
    """Random search: a random machine not chosen before; after all, a new random order.

    Implemented as: uniformly among the machines chosen the fewest times.
    """

    name = "random"
    params_type = NoParams

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """A uniformly random machine among the least tried."""
        n = history.counts
        return Choice(uniform_among(n == n.min(), rng), 0.0)


class Ucb(Strategy[ExplorationParams]):
    """UCB bandit (Alg. 2): every machine once (random order), then argmax mu + sigma + bonus.

    mu, sigma: the sample mean and sample deviation (ddof=1; 0 when n_m = 1) of the machine's
    coverages on this room; n_m = times chosen. Picks of the first round have score 0.0.
    """

    name = "ucb"
    params_type = ExplorationParams

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """An untried machine if there is one, else the UCB argmax."""
        n = history.counts
        untried = n == 0
        if untried.any():
            return Choice(uniform_among(untried, rng), 0.0)
        mu = history.means
        sigma = np.sqrt(np.where(n >= 2, history.variances, 0.0))
        scores = mu + sigma + bonus(self.params.c, history.total + 1, n.astype(np.float64))
        arm = argmax_random(scores, rng)
        return Choice(arm, float(scores[arm]), float(mu[arm]), float(sigma[arm]))


class Recommender(Strategy[ExplorationParams]):
    """Recommender bandit (Alg. 3): argmax PredCoverage + sqrt(PredVariance) + bonus.

    The prediction is the kNN one from the room's measured means (C); n_m = 1 + times chosen.
    """

    name = "recommender"
    params_type = ExplorationParams
    needs_predictor = True

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """The recommender-bandit argmax."""
        pred = self._knn(history)
        sd = np.sqrt(pred.var)
        n = history.counts + 1
        scores = pred.mean + sd + bonus(self.params.c, history.total + 1, n)
        arm = argmax_random(scores, rng)
        return Choice(arm, float(scores[arm]), float(pred.mean[arm]), float(sd[arm]))


class Neo(Strategy[NeoParams]):
    """Neo-Bandit (Alg. 4): argmax BestEstUppBound + bonus, n_m = 1 + times chosen.

    BestEstUppBound = mu_b + s_b, the blend of ``base.neo_blend`` of the kNN prediction (from the
    room's means, as in Alg. 3) and the room's own measurements. The Choice reports mu_b, s_b.
    """

    name = "neo"
    params_type = NeoParams
    needs_predictor = True

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """The Neo-Bandit argmax."""
        pred = self._knn(history)
        mu_b, var_b = neo_blend(pred.mean, pred.var, history, self.params.noise_floor)
        s_b = np.sqrt(var_b)
        n = history.counts + 1
        scores = mu_b + s_b + bonus(self.params.c, history.total + 1, n)
        arm = argmax_random(scores, rng)
        return Choice(arm, float(scores[arm]), float(mu_b[arm]), float(s_b[arm]))


STRATEGIES: dict[str, type[Strategy[Any]]] = {
    cls.name: cls
    for cls in (
        RandomSearch,
        Ucb,
        Recommender,
        Neo,
        ThompsonNeo,
        LatentRoom,
        CorrelatedGaussian,
        KnnGaussianMixture,
    )
}


def make_strategy(name: str, predictor: KnnPredictor | None = None, **params: Any) -> Strategy[Any]:
    """Build the strategy registered as ``name`` with its parameters given by keyword."""
    try:
        cls = STRATEGIES[name]
    except KeyError:
        known = ", ".join(sorted(STRATEGIES))
        raise ValueError(f"unknown strategy {name!r} (known: {known})") from None
    try:
        p = cls.params_type(**params)
    except TypeError as exc:
        raise ValueError(f"bad parameters for {name!r}: {exc}") from None
    return cls(p, predictor)


__all__ = [
    "STRATEGIES",
    "CorrelatedGaussian",
    "LatentRoom",
    "Neo",
    "RandomSearch",
    "Recommender",
    "ThompsonNeo",
    "Ucb",
    "make_strategy",
]
