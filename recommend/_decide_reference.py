"""The plain numpy twin of a decision: ``decide_reference`` is ``decide`` as it was written
before its kernels.

Everything is recomputed from the room's sums on every call (its means and variances), the
random stream is numpy's generator of the same keys (``formats.lazy_stream``), and the
arithmetic around the kNN is numpy on whole arrays: the room's level (``room_scale``), the Neo
blend, the index mean + sd + bonus and its argmax (``base.choose_max``). It must give
what ``recommend.config.decide`` gives, bit for bit (``tests/recommend/test_fast_decide.py``);
``gaussian``, ``latent`` and ``mixture`` condition their posterior from scratch here (their
``conditioned``) where ``decide`` updates the room's kept posterior by its last trial
(``recommend._posterior``): those agree to rounding, not bit for bit. ``fleetrec bench decide``
times the two side by side.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from formats import lazy_stream
from recommend._gaussian import CorrelatedGaussian
from recommend._kernels import SCALE_MAX, SCALE_MIN
from recommend._latent import LatentRoom
from recommend._mixture import KnnGaussianMixture
from recommend.base import Choice, IndexStrategy, Strategy, bonus, choose_max, uniform_among
from recommend.config import RecommenderConfig
from recommend.history import RoomHistory, _means, _variances
from recommend.knn import FloatArray, KnnPredictor, Prediction


def means(h: RoomHistory) -> FloatArray:
    """The room's means, recomputed from its sums."""
    return _means(h.counts, h.sums)


def variances(h: RoomHistory) -> FloatArray:
    """The room's sample variances, recomputed from its sums."""
    return _variances(h.counts, h.sums, h.sumsq)


def room_scale(p: KnnPredictor, obs: FloatArray) -> float:
    """``KnnPredictor.room_scale`` in numpy."""
    seen = ~np.isnan(obs)
    if not p.scale or not seen.any():
        return 1.0
    base = float(p.column_mean[seen].mean())
    if base <= 0:
        return 1.0
    level = float(np.clip(float(np.mean(obs[seen])) / base, SCALE_MIN, SCALE_MAX))
    lo, hi = p.level_range
    return level / min(max(level, lo), hi)


def predict(p: KnnPredictor, h: RoomHistory) -> Prediction:
    """``KnnPredictor.predict`` of the room's means (checked), the level found in numpy."""
    o, kk = p._check(means(h), None, h.own_row)
    f = room_scale(p, o)
    if f != 1.0:
        q = p._predict(o / f, kk, h.own_row)
        return Prediction(q.mean * f, q.var * f * f, q.neighbours)
    return p._predict(o, kk, h.own_row)


def neo_blend(
    mu_p: FloatArray, var_p: FloatArray, h: RoomHistory, noise_floor: float
) -> tuple[FloatArray, FloatArray]:
    """``_neo.neo_blend`` in numpy, on the machines measured twice or more."""
    n = h.counts
    two = n >= 2
    mu_b = mu_p.copy()
    var_b = var_p.copy()
    if two.any():
        s_m2 = np.maximum(variances(h)[two], noise_floor) / n[two]
        s_p2 = var_p[two]
        alpha = s_p2 / (s_p2 + s_m2)
        mu_b[two] = alpha * means(h)[two] + (1.0 - alpha) * mu_p[two]
        var_b[two] = alpha**2 * s_m2 + (1.0 - alpha) ** 2 * s_p2
    return mu_b, var_b


def estimate(strategy: IndexStrategy[Any], h: RoomHistory) -> tuple[FloatArray, FloatArray]:
    """The strategy's (mean, variance) with the numpy pieces for those written here."""
    name = strategy.name
    assert strategy.predictor is not None or name == "ucb"
    if name == "ucb":
        return means(h), np.where(h.counts >= 2, variances(h), 0.0)
    if name == "recommender":
        pred = predict(strategy._predictor(h), h)
        return pred.mean, pred.var
    if name == "neo":
        pred = predict(strategy._predictor(h), h)
        return neo_blend(pred.mean, pred.var, h, strategy.params.noise_floor)
    if isinstance(strategy, CorrelatedGaussian):
        return strategy.conditioned(h, room_scale(strategy._predictor(h), means(h)))
    if isinstance(strategy, LatentRoom):
        return strategy.conditioned(h)
    if isinstance(strategy, KnnGaussianMixture):
        p = strategy._predictor(h)
        knn = predict(p, h)
        mu_g, var_g = strategy.gaussian.conditioned(h, room_scale(p, means(h)))
        w = strategy.params.weight
        mean = w * mu_g + (1.0 - w) * knn.mean
        var = w * var_g + (1.0 - w) * knn.var + w * (1.0 - w) * (mu_g - knn.mean) ** 2
        return neo_blend(mean, var, h, strategy.params.noise_floor)
    return strategy.estimate(h)


def choose(strategy: Strategy[Any], h: RoomHistory, rng: np.random.Generator) -> Choice:
    """``strategy.choose(h, rng)`` with the numpy arithmetic."""
    n = h.counts
    if strategy.name == "random" or (strategy.name == "ucb" and (n == 0).any()):
        return Choice(uniform_among(n == n.min(), rng), 0.0)
    if strategy.name == "thompson":
        pred = predict(strategy._predictor(h), h)
        mu_b, var_b = neo_blend(pred.mean, pred.var, h, strategy.params.noise_floor)
        s_b = np.sqrt(var_b)
        return choose_max(mu_b + s_b * rng.standard_normal(mu_b.size), mu_b, s_b, rng)
    if not isinstance(strategy, IndexStrategy):
        return strategy.choose(h, rng)
    mean, var = estimate(strategy, h)
    sd = np.sqrt(var)
    scores = mean + sd + bonus(strategy.params.c, h.total + 1, n + strategy.prior_count)
    return choose_max(scores, mean, sd, rng)


def decide_reference(
    strategy: Strategy[Any], config: RecommenderConfig, room: str, trial: int, h: RoomHistory
) -> Choice:
    """``recommend.config.decide`` in numpy, with numpy's generator of the same keys."""
    return choose(strategy, h, lazy_stream(config.seed, trial, room))
