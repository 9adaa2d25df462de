"""``neo-map`` on synthetic rooms of two kinds: a right map prior helps, a wrong one is gated."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from formats import FEATURE_NAMES
from recommend import KnnPredictor, RecommenderConfig, RoomHistory, build_strategy
from recommend._neo_map import NeoMap, log_likelihood_ratio

M = 8
BEST = {0: 0, 1: 1}
"""Rooms of kind 0 are best cleaned by machine 0, rooms of kind 1 by machine 1."""


def kind_features(kind: int, rng: np.random.Generator, n: int = 1) -> Any:
    """Map features of ``n`` rooms of a kind: two clusters apart in every feature."""
    centre = np.linspace(1.0, 3.0, len(FEATURE_NAMES)) * (1.0 if kind == 0 else 1.6)
    return centre + rng.normal(0.0, 0.05, (n, len(FEATURE_NAMES)))


def kind_ratings(kind: int, rng: np.random.Generator, n: int = 1) -> Any:
    means = np.full(M, 0.45)
    means[BEST[kind]] = 0.9
    means[BEST[1 - kind]] = 0.6
    return np.clip(means + rng.normal(0.0, 0.02, (n, M)), 0.0, 1.0)


def database(seed: int = 0) -> KnnPredictor:
    """70 rooms of kind 0 and 30 of kind 1, each with its map's features."""
    rng = np.random.default_rng(seed)
    kinds = [0] * 70 + [1] * 30
    R = np.vstack([kind_ratings(k, rng) for k in kinds])
    predictor = RecommenderConfig().predictor(R)
    predictor.room_features = np.vstack([kind_features(k, rng) for k in kinds])
    return predictor


def strategies(predictor: KnnPredictor) -> tuple[Any, Any]:
    config = RecommenderConfig()
    return build_strategy("neo", config, predictor), build_strategy("neo-map", config, predictor)


def regret(strategy: Any, kind: int, features: Any, seed: int, trials: int = 10) -> float:
    """Mean regret over ``trials`` trials in a room of ``kind`` whose map has ``features``."""
    rng = np.random.default_rng(seed)
    truth = kind_ratings(kind, np.random.default_rng(seed + 1000))[0]
    h = RoomHistory(M)
    h.features = features
    total = 0.0
    for _ in range(trials):
        arm = strategy.choose(h, rng).arm
        total += float(truth.max() - truth[arm])
        h.update(arm, float(np.clip(truth[arm] + rng.normal(0.0, 0.05), 0.0, 1.0)))
    return total / trials


def test_a_right_prior_finds_the_best_machine_at_once() -> None:
    predictor = database()
    neo, neo_map = strategies(predictor)
    rng = np.random.default_rng(5)
    room = kind_features(1, rng)[0]
    h = RoomHistory(M)
    h.features = room
    assert isinstance(neo_map, NeoMap)
    assert neo_map.map_prior(h) is not None
    assert neo_map.choose(h, rng).arm == 1  # the map says: a room of kind 1
    assert neo.choose(h, rng).arm == 0  # the database's means say machine 0
    plain = np.mean([regret(neo, 1, room, s) for s in range(10)])
    mapped = np.mean([regret(neo_map, 1, room, s) for s in range(10)])
    assert mapped < 0.2 * plain, (mapped, plain)  # measured: 0.029 against 0.29


def test_a_prior_the_measurements_contradict_is_gated_off() -> None:
    predictor = database()
    neo, neo_map = strategies(predictor)
    looks_like_0 = kind_features(0, np.random.default_rng(6))[0]
    h = RoomHistory(M)
    h.features = looks_like_0  # the map says kind 0: machine 0 at 0.9 ...
    assert neo_map.map_prior(h) is not None
    h.update(0, 0.46)  # ... but it measures 0.46, as in a room of neither kind
    h.update(0, 0.44)
    assert neo_map.map_prior(h) is None
    mean_n, var_n = neo.estimate(h)
    mean_m, var_m = neo_map.estimate(h)
    np.testing.assert_array_equal(mean_m, mean_n)
    np.testing.assert_array_equal(var_m, var_n)


def test_residuals_below_the_gate_widen_the_prior_by_their_shrunk_mean() -> None:
    predictor = database()
    room = kind_features(0, np.random.default_rng(9))[0]
    graded = build_strategy("neo-map", RecommenderConfig(map_trust=1.0), predictor)
    fixed = build_strategy("neo-map", RecommenderConfig(map_trust=1e6), predictor)  # ~never
    assert isinstance(graded, NeoMap)
    assert isinstance(fixed, NeoMap)
    h = RoomHistory(M)
    h.features = room
    before = graded.map_prior(h)
    assert before is not None  # nothing measured: the prior as its neighbours give it
    mu, var = before
    h.update(0, float(mu[0]))  # a measurement the prior foresaw: no residual, no change
    after = graded.map_prior(h)
    assert after is not None
    np.testing.assert_array_equal(after[1], var)
    h = RoomHistory(M)
    h.features = room
    h.update(0, float(mu[0]) - 0.3)  # 0.3 below the prior's mean: r^2 of about 4, below the gate
    r2 = graded.residuals(h, mu, var)
    assert r2.shape == (1,)
    assert 1.0 < r2[0] < 16.0
    widened = graded.map_prior(h)
    assert widened is not None
    np.testing.assert_allclose(widened[1], var * (1.0 + r2[0]) / 2.0)
    kept = fixed.map_prior(h)
    assert kept is not None
    np.testing.assert_allclose(kept[1], var * (1e6 + r2[0]) / (1e6 + 1))
    # the wider prior pulls the estimate less far from the plain Neo's than the fixed one
    plain = build_strategy("neo", RecommenderConfig(), predictor).estimate(h)[0]  # type: ignore[attr-defined]
    gap_graded = np.abs(graded.estimate(h)[0] - plain).sum()
    gap_fixed = np.abs(fixed.estimate(h)[0] - plain).sum()
    assert gap_graded < gap_fixed


def test_a_prior_the_database_mean_explains_better_loses_weight_by_the_evidence() -> None:
    predictor = database()
    room = kind_features(0, np.random.default_rng(10))[0]  # the map says kind 0: machine 0 at 0.9
    config = RecommenderConfig(map_evidence=0.0, map_trust=1e6)
    graded = build_strategy("neo-map", config, predictor)
    fixed = build_strategy("neo-map", RecommenderConfig(map_trust=1e6), predictor)  # never
    assert isinstance(graded, NeoMap)
    assert isinstance(fixed, NeoMap)
    assert graded.maps is not None
    h = RoomHistory(M)
    h.features = room
    prior = graded.map_prior(h)
    assert prior is not None
    mu, var = prior
    for _ in range(5):  # machine 0 measures 0.8: the database's mean (0.81), not its map's
        h.update(0, 0.8)
    err = config.noise_floor / 5
    mu_d, var_d = graded.maps.population
    assert abs(mu_d[0] - 0.81) < 0.01  # 70 rooms of kind 0 at 0.9, 30 of kind 1 at 0.6
    log_map = -0.5 * ((0.8 - mu[0]) ** 2 / (var[0] + err) + np.log(var[0] + err))
    log_db = -0.5 * ((0.8 - mu_d[0]) ** 2 / (var_d[0] + err) + np.log(var_d[0] + err))
    assert log_db > log_map  # the room is more like the database than like its neighbours
    widened = graded.map_prior(h)
    kept = fixed.map_prior(h)
    assert widened is not None
    assert kept is not None
    np.testing.assert_allclose(kept[1], var, rtol=1e-5)  # below the gate, the rule off: kept
    np.testing.assert_allclose(widened[1], var * np.exp(log_db - log_map), rtol=1e-5)
    h.update(1, 0.6)  # a second machine as the map foresaw (kind 0: machine 1 at 0.6)
    again = graded.map_prior(h)
    assert again is not None
    assert again[1][0] < widened[1][0]  # evidence for the map: less wide


def test_the_log_likelihood_ratio_is_that_of_two_normal_predictions() -> None:
    from scipy.stats import norm

    means, err = np.array([0.5, 0.7, 0.2]), np.array([0.01, 0.004, 0.02])
    a = (np.array([0.45, 0.8, 0.3]), np.array([0.002, 0.01, 0.005]))
    b = (np.array([0.6, 0.6, 0.6]), np.array([0.03, 0.03, np.inf]))  # no variance: left out
    want = sum(
        norm.logpdf(means[i], a[0][i], np.sqrt(a[1][i] + err[i]))
        - norm.logpdf(means[i], b[0][i], np.sqrt(b[1][i] + err[i]))
        for i in range(2)
    )
    assert log_likelihood_ratio(means, a, b, err) == pytest.approx(want, rel=1e-12)
    assert log_likelihood_ratio(means, a, a, err) == 0.0


def test_a_room_outside_the_range_or_without_a_map_is_the_plain_neo() -> None:
    predictor = database()
    neo, neo_map = strategies(predictor)
    far = kind_features(0, np.random.default_rng(7))[0] * 5.0  # a home among single rooms
    for features in (far, None):
        h = RoomHistory(M)
        h.features = features
        h.update(2, 0.5)
        assert neo_map.map_prior(h) is None
        np.testing.assert_array_equal(neo_map.estimate(h)[0], neo.estimate(h)[0])
    bare = RecommenderConfig().predictor(predictor.ratings)  # a database without maps
    h = RoomHistory(M)
    h.features = far
    assert build_strategy("neo-map", RecommenderConfig(), bare).map_prior(h) is None  # type: ignore[attr-defined]


def test_the_weight_zero_is_the_plain_neo_and_parameters_are_checked() -> None:
    predictor = database()
    neo = build_strategy("neo", RecommenderConfig(), predictor)
    off = build_strategy("neo-map", RecommenderConfig(map_weight=0.0), predictor)
    h = RoomHistory(M)
    h.features = kind_features(1, np.random.default_rng(8))[0]
    np.testing.assert_allclose(off.estimate(h)[0], neo.estimate(h)[0])  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="map_gate"):
        RecommenderConfig(map_gate=0.0)
    with pytest.raises(ValueError, match="map_k"):
        build_strategy("neo-map", RecommenderConfig(), predictor, {"map_k": 0.5})
    with pytest.raises(ValueError, match="map_trust"):
        build_strategy("neo-map", RecommenderConfig(), predictor, {"map_trust": 0.0})
    with pytest.raises(ValueError, match="map_evidence"):
        RecommenderConfig(map_evidence=-1.0)
