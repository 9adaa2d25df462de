"""The recommender (kNN over the rating matrix) and the strategies: pure numpy, no I/O.

Public API: ``RecommenderConfig`` (what runs, with ``build_strategy`` and ``decide``, the one way
the server and the experiment decide), ``RoomHistory`` (what a strategy sees of a room),
``KnnPredictor`` (Alg. 1), ``Strategy`` and ``Choice`` (the interface), ``STRATEGIES`` (the
registry) with ``make_strategy``, and each strategy's class and parameters.

The names are imported on first use (PEP 562), so that ``import server.recommend.config`` does
not load numba and SciPy: the command line starts at once and pays only for what it runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

if TYPE_CHECKING:
    from server.recommend._gaussian import CorrelatedGaussian, GaussianParams
    from server.recommend._latent import LatentParams, LatentRoom
    from server.recommend._mixture import KnnGaussianMixture, MixtureParams
    from server.recommend._neo import Neo, NeoParams
    from server.recommend._recommender import Recommender
    from server.recommend._ucb import Ucb
    from server.recommend.base import Strategy
    from server.recommend.config import ConfigError, RecommenderConfig, build_strategy, decide
    from server.recommend.history import RoomHistory
    from server.recommend.knn import KnnPredictor, rating_matrix
    from server.recommend.strategies import STRATEGIES, make_params, make_strategy, strategy_class

_WHERE = {
    "ConfigError": "server.recommend.config",
    "CorrelatedGaussian": "server.recommend._gaussian",
    "GaussianParams": "server.recommend._gaussian",
    "KnnGaussianMixture": "server.recommend._mixture",
    "KnnPredictor": "server.recommend.knn",
    "LatentParams": "server.recommend._latent",
    "LatentRoom": "server.recommend._latent",
    "MixtureParams": "server.recommend._mixture",
    "Neo": "server.recommend._neo",
    "NeoParams": "server.recommend._neo",
    "Recommender": "server.recommend._recommender",
    "RecommenderConfig": "server.recommend.config",
    "RoomHistory": "server.recommend.history",
    "STRATEGIES": "server.recommend.strategies",
    "Strategy": "server.recommend.base",
    "Ucb": "server.recommend._ucb",
    "build_strategy": "server.recommend.config",
    "decide": "server.recommend.config",
    "make_params": "server.recommend.strategies",
    "make_strategy": "server.recommend.strategies",
    "strategy_class": "server.recommend.strategies",
    "rating_matrix": "server.recommend.knn",
}

__all__ = [
    "STRATEGIES",
    "ConfigError",
    "CorrelatedGaussian",
    "GaussianParams",
    "KnnGaussianMixture",
    "KnnPredictor",
    "LatentParams",
    "LatentRoom",
    "MixtureParams",
    "Neo",
    "NeoParams",
    "Recommender",
    "RecommenderConfig",
    "RoomHistory",
    "Strategy",
    "Ucb",
    "build_strategy",
    "decide",
    "make_params",
    "make_strategy",
    "rating_matrix",
    "strategy_class",
]

__getattr__ = lazy_attributes(__name__, _WHERE)
