"""The recommender (kNN over the rating matrix) and the strategies: pure numpy, no I/O.

Public API: ``RecommenderConfig`` (what runs, with ``build_strategy`` and ``decide``, the one way
the server and the experiment decide), ``RoomHistory`` (what a strategy sees of a room),
``KnnPredictor`` (Alg. 1), ``Strategy`` and ``Choice`` (the interface), ``STRATEGIES`` (the
registry) with ``make_strategy``, and each strategy's class and parameters.

The names are imported on first use (PEP 562), so that ``import recommend.config`` does
not load numba and SciPy: the command line starts at once and pays only for what it runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

if TYPE_CHECKING:
    from recommend._decide_reference import decide_reference
    from recommend._gaussian import CorrelatedGaussian, GaussianParams
    from recommend._latent import LatentParams, LatentRoom
    from recommend._mixture import KnnGaussianMixture, MixtureParams
    from recommend._neo import Neo, NeoParams
    from recommend._recommender import Recommender
    from recommend._ucb import Ucb
    from recommend.base import Strategy
    from recommend.config import ConfigError, RecommenderConfig, build_strategy, decide
    from recommend.history import RoomHistory
    from recommend.knn import KnnPredictor, rating_matrix
    from recommend.strategies import STRATEGIES, make_params, make_strategy, strategy_class

_WHERE = {
    "ConfigError": "recommend.config",
    "CorrelatedGaussian": "recommend._gaussian",
    "GaussianParams": "recommend._gaussian",
    "KnnGaussianMixture": "recommend._mixture",
    "KnnPredictor": "recommend.knn",
    "LatentParams": "recommend._latent",
    "LatentRoom": "recommend._latent",
    "MixtureParams": "recommend._mixture",
    "Neo": "recommend._neo",
    "NeoParams": "recommend._neo",
    "Recommender": "recommend._recommender",
    "RecommenderConfig": "recommend.config",
    "RoomHistory": "recommend.history",
    "STRATEGIES": "recommend.strategies",
    "Strategy": "recommend.base",
    "Ucb": "recommend._ucb",
    "build_strategy": "recommend.config",
    "decide": "recommend.config",
    "decide_reference": "recommend._decide_reference",
    "make_params": "recommend.strategies",
    "make_strategy": "recommend.strategies",
    "strategy_class": "recommend.strategies",
    "rating_matrix": "recommend.knn",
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
    "decide_reference",
    "make_params",
    "make_strategy",
    "rating_matrix",
    "strategy_class",
]

__getattr__ = lazy_attributes(__name__, _WHERE)
