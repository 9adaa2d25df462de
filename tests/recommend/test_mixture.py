"""``mixture``: the Neo-Bandit on the mixture of the kNN and Gaussian predictions."""

from __future__ import annotations

import numpy as np
import pytest

from recommend import (
    CorrelatedGaussian,
    GaussianParams,
    KnnGaussianMixture,
    KnnPredictor,
    MixtureParams,
    RoomHistory,
    make_strategy,
)
from recommend._neo import neo_blend


@pytest.fixture
def world() -> tuple[KnnPredictor, RoomHistory]:
    rng = np.random.default_rng(4)
    R = np.clip(rng.random((60, 12)) * 0.6 + 0.1, 0, 1)
    R[rng.random(R.shape) < 0.05] = np.nan
    h = RoomHistory.from_trials(12, [(0, 0.4), (3, 0.55), (3, 0.45), (7, 0.2), (0, 0.5), (0, 0.35)])
    return KnnPredictor(R, 8), h


def test_weight_zero_is_the_neo_bandit(world: tuple[KnnPredictor, RoomHistory]) -> None:
    predictor, h = world
    mix = make_strategy("mixture", predictor, c=0.01, noise_floor=0.02, weight=0.0)
    neo = make_strategy("neo", predictor, c=0.01, noise_floor=0.02)
    for seed in range(5):
        a, b = (
            mix.choose(h, np.random.default_rng(seed)),
            neo.choose(h, np.random.default_rng(seed)),
        )
        assert a.arm == b.arm
        assert a.score == pytest.approx(b.score, abs=1e-12)


def test_prediction_is_the_two_component_mixture(world: tuple[KnnPredictor, RoomHistory]) -> None:
    predictor, h = world
    mix = KnnGaussianMixture(MixtureParams(noise_floor=0.02, weight=0.3), predictor)
    mean, var = mix.prediction(h)
    knn = predictor.predict(h.means)
    mu_g, var_g = CorrelatedGaussian(GaussianParams(noise_floor=0.02), predictor).estimate(h)
    np.testing.assert_allclose(mean, 0.3 * mu_g + 0.7 * knn.mean)
    np.testing.assert_allclose(var, 0.3 * var_g + 0.7 * knn.var + 0.21 * (mu_g - knn.mean) ** 2)
    assert (var >= np.minimum(var_g, knn.var) - 1e-15).all()  # disagreement only widens it
    got = mix.choose(h, np.random.default_rng(0))
    mu_b, var_b = neo_blend(mean, var, h, 0.02)
    scores = mu_b + np.sqrt(var_b) + 0.01 * np.sqrt(2 * np.log(7) / (h.counts + 1))
    assert got.arm == int(np.argmax(scores))
    assert got.score == pytest.approx(float(scores.max()), abs=1e-12)


def test_bad_weight_is_refused(world: tuple[KnnPredictor, RoomHistory]) -> None:
    with pytest.raises(
        ValueError, match=r"^bad parameters for 'mixture': weight must be <= 1, got 1\.5$"
    ):
        make_strategy("mixture", world[0], weight=1.5)
