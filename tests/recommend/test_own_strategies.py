"""Our strategies beyond the paper (thompson, latent, gaussian) against hand-worked cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from recommend import (
    CorrelatedGaussian,
    KnnPredictor,
    LatentParams,
    LatentRoom,
    RoomHistory,
    make_strategy,
)
from recommend._gaussian import EIG_FLOOR, room_covariance
from tests.recommend.cases import CASE_A, predictor

NAN = np.nan


def test_thompson_hand_worked() -> None:
    # Case A of test_strategies: mu_b = [0.5, 0.4232, 0.7/3], s_b^2 = [0.02, 0.0032, 0.06/9].
    # default_rng(0).standard_normal(3) = [0.125730, -0.132105, 0.640423], so the draws are
    # 0.5 + 0.141421 * 0.125730 = 0.517781, 0.4232 - 0.056569 * 0.132105 = 0.415727,
    # 0.233333 + 0.081650 * 0.640423 = 0.285624 -> m0.
    h = RoomHistory.from_trials(3, CASE_A)
    got = make_strategy("thompson", predictor()).choose(h, np.random.default_rng(0))
    assert got.arm == 0
    assert got.score == pytest.approx(0.5 + math.sqrt(0.02) * 0.1257302210933933, abs=1e-12)
    assert got.predicted_mean == pytest.approx(0.5, abs=1e-12)


def test_thompson_samples_every_plausible_machine() -> None:
    s = make_strategy("thompson", predictor())
    h = RoomHistory.from_trials(3, CASE_A)
    picks = {s.choose(h, np.random.default_rng(i)).arm for i in range(200)}
    assert picks == {0, 1, 2}


# Latent, bandwidth 0: H = 0.01 I. Two rooms, A = [[0.2, 0.8], [0.6, 0.4]]; m0 measured once, 0.3.
# K = 0.01 + 0.01 = 0.02; residuals r = 0.1 (room 0), -0.3 (room 1);
# log w = -r^2 / (2 K) = -0.25, -2.25 -> w0 = 1 / (1 + e^-2) = 0.880797, w1 = 0.119203.
# Given a room: m0 ~ A[q, 0] + (0.01 / 0.02) r_q = 0.25 | 0.45, var 0.01 - 0.01^2 / 0.02 = 0.005;
# m1 ~ A[q, 1] = 0.8 | 0.4, var 0.01 (no correlation in H).
# Mixture: m0 mean 0.273841, var 0.005 + w0 w1 0.2^2 = 0.009200; m1 mean 0.752319,
# var 0.01 + w0 w1 0.4^2 = 0.026801. t = 2, n = [2, 1]: bonus 0.008326, 0.011774.
# Scores: 0.273841 + 0.095917 + 0.008326 = 0.378084; 0.752319 + 0.163709 + 0.011774 = 0.927802.
R2 = np.array([[0.2, 0.8], [0.6, 0.4]])
W0 = 1.0 / (1.0 + math.exp(-2.0))
W1 = 1.0 - W0


def latent_case() -> tuple[LatentRoom, RoomHistory]:
    """The hand-worked latent strategy and history above."""
    s = LatentRoom(LatentParams(bandwidth=0.0), KnnPredictor(R2, k=1))
    return s, RoomHistory.from_trials(2, [(0, 0.3)])


def test_latent_weights_and_posterior_hand_worked() -> None:
    s, h = latent_case()
    np.testing.assert_allclose(s.weights(h), [W0, W1], atol=1e-12)
    mean, var = s.estimate(h)
    np.testing.assert_allclose(mean, [0.25 * W0 + 0.45 * W1, 0.8 * W0 + 0.4 * W1], atol=1e-12)
    np.testing.assert_allclose(var, [0.005 + W0 * W1 * 0.04, 0.01 + W0 * W1 * 0.16], atol=1e-12)


def test_latent_choice_hand_worked() -> None:
    s, h = latent_case()
    got = s.choose(h, np.random.default_rng(0))
    mean1, var1 = 0.8 * W0 + 0.4 * W1, 0.01 + W0 * W1 * 0.16
    assert got.arm == 1
    expected = mean1 + math.sqrt(var1) + 0.01 * math.sqrt(2 * math.log(2))
    assert got.score == pytest.approx(expected, abs=1e-12)
    assert got.predicted_mean == pytest.approx(mean1, abs=1e-12)


def test_latent_prior_and_missing_ratings() -> None:
    # No data: uniform weights; mean = column means of A, var = diag(H) + spread of A.
    R = np.array([[0.2, NAN], [0.6, 0.4], [0.4, 0.6]])  # the hole counts as the mean, 0.5
    s = LatentRoom(LatentParams(bandwidth=0.0), KnnPredictor(R, k=1))
    mean, var = s.estimate(RoomHistory(2))
    np.testing.assert_allclose(mean, [0.4, 0.5], atol=1e-12)
    np.testing.assert_allclose(var, [0.01 + 0.08 / 3, 0.01 + 0.02 / 3], atol=1e-12)
    w = s.weights(RoomHistory.from_trials(2, [(1, 0.45)]))
    assert w.sum() == pytest.approx(1.0)
    assert np.isfinite(w).all()


def test_latent_kernel_carries_evidence_to_correlated_machines() -> None:
    # m1 = m0 + 0.1 in every room: with bandwidth > 0, measuring m0 high raises m1's mean more
    # than the diagonal kernel (bandwidth 0) does.
    rng = np.random.default_rng(0)
    base = rng.uniform(0.2, 0.7, size=50)
    R = np.column_stack([base, base + 0.1, rng.uniform(0.2, 0.7, size=50)])
    p = KnnPredictor(R, k=5)
    h = RoomHistory.from_trials(3, [(0, 0.8)] * 4)
    flat = LatentRoom(LatentParams(bandwidth=0.0), p).estimate(h)[0][1]
    wide = LatentRoom(LatentParams(bandwidth=1.0), p).estimate(h)[0][1]
    assert wide > flat


# Gaussian: R = [[0.2, 0.3], [0.4, 0.7], [0.6, 0.5]]: means 0.4, 0.5; variances 0.04, 0.04,
# covariance (0.04 + 0 + 0) / 2 = 0.02; minus the rating noise 0.01 on the diagonal:
# Sigma = [[0.03, 0.02], [0.02, 0.03]] (eigenvalues 0.05, 0.01: no clipping).
# m0 measured twice (0.5, 0.7): ybar 0.6, noise 0.01 / 2 = 0.005, K = 0.035, residual 0.2.
# m0: mean 0.4 + 0.03/0.035 * 0.2 = 0.571429, var 0.03 - 0.03^2/0.035 = 0.004286;
# m1: mean 0.5 + 0.02/0.035 * 0.2 = 0.614286, var 0.03 - 0.02^2/0.035 = 0.018571.
# t = 3, n = [3, 1]: bonus 0.01 sqrt(2 ln 3 / n) = 0.008558, 0.014823.
# Scores: 0.571429 + 0.065465 + 0.008558 = 0.645452; 0.614286 + 0.136277 + 0.014823 = 0.765386.
R3 = np.array([[0.2, 0.3], [0.4, 0.7], [0.6, 0.5]])


def test_room_covariance_hand_worked() -> None:
    p = KnnPredictor(R3, k=1)
    cov = room_covariance(R3, p.column_mean, np.asarray(p.column_var), 0.01)
    np.testing.assert_allclose(cov, [[0.03, 0.02], [0.02, 0.03]], atol=1e-12)


def test_room_covariance_is_positive_definite_with_holes() -> None:
    rng = np.random.default_rng(0)
    R = rng.random((6, 10))
    R[rng.random(R.shape) < 0.4] = NAN
    p = KnnPredictor(R, k=1)
    cov = room_covariance(R, p.column_mean, np.asarray(p.column_var), 0.01)
    np.testing.assert_allclose(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() >= EIG_FLOOR * (1 - 1e-9)


def test_gaussian_hand_worked() -> None:
    s = CorrelatedGaussian(predictor=KnnPredictor(R3, k=1))
    h = RoomHistory.from_trials(2, [(0, 0.5), (0, 0.7)])
    mean, var = s.estimate(h)
    np.testing.assert_allclose(mean, [0.4 + 0.03 / 0.035 * 0.2, 0.5 + 0.02 / 0.035 * 0.2])
    np.testing.assert_allclose(var, [0.03 - 0.03**2 / 0.035, 0.03 - 0.02**2 / 0.035], atol=1e-12)
    got = s.choose(h, np.random.default_rng(0))
    assert got.arm == 1
    expected = (
        0.5
        + 0.02 / 0.035 * 0.2
        + math.sqrt(0.03 - 0.02**2 / 0.035)
        + 0.01 * math.sqrt(2 * math.log(3))
    )
    assert got.score == pytest.approx(expected, abs=1e-12)


def test_gaussian_prior_is_the_database() -> None:
    s = CorrelatedGaussian(predictor=KnnPredictor(R3, k=1))
    mean, var = s.estimate(RoomHistory(2))
    np.testing.assert_allclose(mean, [0.4, 0.5], atol=1e-12)
    np.testing.assert_allclose(var, [0.03, 0.03], atol=1e-12)
    # t = 1, no bonus: m0 scores 0.4 + sqrt(0.03), m1 0.5 + sqrt(0.03) -> m1.
    assert s.choose(RoomHistory(2), np.random.default_rng(0)).arm == 1
