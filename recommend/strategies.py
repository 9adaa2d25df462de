"""The registry of strategies: every name the server and the experiment know, and its class.

The paper's four (SPEC "The strategies", Alg. 2-4) and our own, one module each behind
``base.Strategy``: ``random``, ``ucb``, ``recommender``, ``neo``; ``thompson`` (Thompson sampling on
the Neo blend), ``latent`` (a posterior over which training rooms this room resembles),
``gaussian`` (a correlated-arms Gaussian posterior) and ``mixture`` (the Neo-Bandit on a mixture of
the kNN and Gaussian predictions), ``neo-map`` (the Neo-Bandit with a gated prior from the room's
map). How each fares is measured in ``docs/results``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import ValidationError

from recommend._gaussian import CorrelatedGaussian
from recommend._latent import LatentRoom
from recommend._mixture import KnnGaussianMixture
from recommend._neo import Neo
from recommend._neo_map import NeoMap
from recommend._params import Params, describe
from recommend._random_search import RandomSearch
from recommend._recommender import Recommender
from recommend._thompson import ThompsonNeo
from recommend._ucb import Ucb
from recommend.base import Strategy
from recommend.knn import KnnPredictor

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
        NeoMap,
    )
}
"""Every registered strategy by name."""


def strategy_class(name: str) -> type[Strategy[Any]]:
    """The class registered as ``name`` (ValueError listing the known names)."""
    try:
        return STRATEGIES[name]
    except KeyError:
        known = ", ".join(sorted(STRATEGIES))
        raise ValueError(f"unknown strategy {name!r} (known: {known})") from None


def make_params(name: str, values: Mapping[str, Any]) -> Params:
    """Strategy ``name``'s parameters from ``values`` (ValueError naming the strategy and field)."""
    cls = strategy_class(name)
    try:
        return cls.params_type(**values)
    except ValidationError as exc:
        raise ValueError(f"bad parameters for {name!r}: {describe(exc)}") from None


def make_strategy(name: str, predictor: KnnPredictor | None = None, **params: Any) -> Strategy[Any]:
    """Build the strategy registered as ``name`` with its parameters given by keyword."""
    return strategy_class(name)(make_params(name, params), predictor)
