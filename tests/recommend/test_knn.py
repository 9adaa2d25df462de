"""The kNN predictor: hand-worked cases, the fallbacks, and agreement with the reference twin."""

from __future__ import annotations

import re

import numpy as np
import pytest

from recommend import KnnPredictor
from recommend._knn_reference import predict_reference
from recommend.knn import UNKNOWN_MEAN, UNKNOWN_VAR, column_stats, predict

NAN = np.nan

# 4 rooms x 3 machines with holes. Column stats (ddof=1):
#   m0: 0.2, 0.3, 0.6 -> mean 0.36667, var ((-1/6)^2 + (-1/15)^2 + (7/30)^2) / 2 = 0.0433333
#   m1: 0.4, 0.8, 0.5 -> mean 0.56667, var 0.0433333 (same deviations)
#   m2: 0.9, 0.1, 0.5 -> mean 0.5, var (0.16 + 0.16 + 0) / 2 = 0.16
R4 = np.array(
    [
        [0.2, 0.4, NAN],
        [0.3, NAN, 0.9],
        [0.6, 0.8, 0.1],
        [NAN, 0.5, 0.5],
    ]
)
COL_MEAN = np.array([1.1 / 3, 1.7 / 3, 0.5])
COL_VAR = np.array([0.13 / 3, 0.13 / 3, 0.16])
OBS = np.array([0.3, 0.5, NAN])
# Distances from OBS (RMS over the common machines):
#   q0: common {0,1}, diffs -0.1, -0.1 -> sqrt(0.02 / 2) = 0.1
#   q1: common {0}, diff 0 -> 0;  q2: common {0,1}, diffs 0.3, 0.3 -> 0.3;  q3: common {1} -> 0
# Order: q1, q3 (tie at 0, lower index first), q0, q2.


def test_column_stats() -> None:
    mean, var = column_stats(R4)
    np.testing.assert_allclose(mean, COL_MEAN, atol=1e-12)
    np.testing.assert_allclose(var, COL_VAR, atol=1e-12)


def test_neighbour_order_and_ties() -> None:
    p = KnnPredictor(R4, k=4)
    assert p.neighbours(OBS).tolist() == [1, 3, 0, 2]


def test_hand_worked_k2_falls_back_to_column_variance() -> None:
    # Neighbours q1, q3. m0: only q1 rates it -> mean 0.3, var = column var (n < 2).
    # m1: only q3 -> 0.5, column var. m2: 0.9, 0.5 -> mean 0.7, var (0.04 + 0.04) / 1 = 0.08.
    pred = predict(R4, OBS, k=2)
    assert pred.neighbours.tolist() == [1, 3]
    np.testing.assert_allclose(pred.mean, [0.3, 0.5, 0.7], atol=1e-12)
    np.testing.assert_allclose(pred.var, [COL_VAR[0], COL_VAR[1], 0.08], atol=1e-12)


def test_hand_worked_k3() -> None:
    # Neighbours q1, q3, q0. m0: 0.3, 0.2 -> 0.25, var 0.005; m1: 0.5, 0.4 -> 0.45, 0.005;
    # m2: 0.9, 0.5 -> 0.7, 0.08.
    pred = predict(R4, OBS, k=3)
    np.testing.assert_allclose(pred.mean, [0.25, 0.45, 0.7], atol=1e-12)
    np.testing.assert_allclose(pred.var, [0.005, 0.005, 0.08], atol=1e-12)


def test_min_overlap_excludes_rooms() -> None:
    # min_overlap 2: q1 and q3 share one machine only; neighbours q0, q2.
    # m0: 0.2, 0.6 -> 0.4, var 0.08; m1: 0.4, 0.8 -> 0.6, 0.08; m2: only q2 (0.1) -> column var.
    pred = predict(R4, OBS, k=2, min_overlap=2)
    assert pred.neighbours.tolist() == [0, 2]
    np.testing.assert_allclose(pred.mean, [0.4, 0.6, 0.1], atol=1e-12)
    np.testing.assert_allclose(pred.var, [0.08, 0.08, 0.16], atol=1e-12)


def test_no_valid_neighbour_gives_database_stats() -> None:
    # Without q2 no room shares all three machines the room measured.
    R = R4[[0, 1, 3]]
    pred = predict(R, np.array([0.3, 0.5, 0.5]), k=2, min_overlap=3)
    assert pred.neighbours.size == 0
    mean, var = column_stats(R)
    np.testing.assert_allclose(pred.mean, mean, atol=1e-12)
    np.testing.assert_allclose(pred.var, var, atol=1e-12)


def test_overlap_needed_is_at_most_what_the_room_measured() -> None:
    # The room measured two machines: min_overlap 3 asks for both, so q0 and q2 (which share
    # both) qualify and q1, q3 (one each) do not, as with min_overlap 2.
    assert predict(R4, OBS, k=4, min_overlap=3).neighbours.tolist() == [0, 2]
    assert predict_reference(R4, OBS, k=4, min_overlap=3).neighbours.tolist() == [0, 2]


def test_shrink_makes_rows_that_share_few_machines_farther() -> None:
    # Row 0 is full and differs by 0.1 on each of three machines (RMS 0.1); row 1 is a partial
    # row that matches the one machine it has exactly (RMS 0). Plain RMS takes row 1; shrunk by
    # 2 pseudo-machines at D0 (here 2 * mean column variance), row 1's distance is
    # sqrt(2 D0 / 3) and row 0's sqrt((0.03 + 2 D0) / 5), so row 0 is nearer.
    R = np.array([[0.6, 0.6, 0.6], [0.5, NAN, NAN], [0.1, 0.9, 0.3]])
    obs = np.array([0.5, 0.5, 0.5])
    assert predict(R, obs, k=1).neighbours.tolist() == [1]
    p = KnnPredictor(R, 1, shrink=2.0)
    d0 = p.typical_d2
    assert np.sqrt(2 * d0 / 3) > np.sqrt((0.03 + 2 * d0) / 5)
    assert p.neighbours(obs).tolist() == [0]
    assert predict_reference(R, obs, 1, shrink=2.0).neighbours.tolist() == [0]
    # with every row full the ranking is the plain one
    full = R[[0, 2]]
    assert KnnPredictor(full, 2, shrink=5.0).neighbours(obs).tolist() == [0, 1]


def test_a_room_is_never_its_own_neighbour() -> None:
    # The room's own row (1) is its nearest (distance 0) until it is excluded.
    R = np.array([[0.2, 0.4, 0.6], [0.5, 0.5, NAN], [0.6, 0.5, 0.1]])
    obs = np.array([0.5, 0.5, NAN])
    p = KnnPredictor(R, 2)
    assert p.neighbours(obs).tolist()[0] == 1
    assert p.neighbours(obs, exclude=1).tolist() == [2, 0]
    pred = p.predict(obs, exclude=1)
    assert 1 not in pred.neighbours.tolist()
    assert predict_reference(R, obs, 2, exclude=1).neighbours.tolist() == [2, 0]
    with pytest.raises(ValueError, match="exclude must be a row of R or -1"):
        p.predict(obs, exclude=3)


def test_empty_observation_gives_database_stats() -> None:
    pred = KnnPredictor(R4, k=2).predict(np.full(3, NAN))
    assert pred.neighbours.size == 0
    np.testing.assert_allclose(pred.mean, COL_MEAN, atol=1e-12)
    np.testing.assert_allclose(pred.var, COL_VAR, atol=1e-12)


def test_distance_is_normalised_by_common_count() -> None:
    # Room 0 differs by 0.1 on two machines: RMS 0.1 (plain Euclid 0.141).
    # Room 1 differs by 0.12 on its one common machine: 0.12. Normalised, room 0 is nearer.
    R = np.array([[0.6, 0.6, 0.0], [0.62, NAN, 1.0]])
    obs = np.array([0.5, 0.5, NAN])
    assert predict(R, obs, k=1).neighbours.tolist() == [0]
    assert predict_reference(R, obs, k=1).neighbours.tolist() == [0]


def test_exact_ties_go_to_the_lower_index() -> None:
    # Distances 0.25, 0.25, 0.4, 0.25 (exact in binary): k=2 takes rooms 0 and 1.
    R = np.array([[0.75, 0.0], [0.25, 1.0], [0.9, 0.5], [0.25, 0.3]])
    obs = np.array([0.5, NAN])
    pred = predict(R, obs, k=2)
    assert pred.neighbours.tolist() == [0, 1]
    np.testing.assert_allclose(pred.mean, [0.5, 0.5], atol=1e-12)


def test_unrated_and_single_rating_columns() -> None:
    R = np.array([[0.2, NAN, 0.4], [0.4, NAN, NAN]])
    mean, var = column_stats(R)
    np.testing.assert_allclose(mean, [0.3, UNKNOWN_MEAN, 0.4])
    np.testing.assert_allclose(var, [0.02, UNKNOWN_VAR, UNKNOWN_VAR])
    pred = predict(R, np.array([0.2, NAN, NAN]), k=2)
    assert pred.mean[1] == UNKNOWN_MEAN
    assert pred.var[1] == UNKNOWN_VAR


def test_k_larger_than_database() -> None:
    pred = predict(R4, OBS, k=50)
    assert pred.neighbours.tolist() == [1, 3, 0, 2]


@pytest.mark.parametrize("seed", range(6))
def test_agrees_with_reference_twin(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rooms, machines = int(rng.integers(5, 60)), int(rng.integers(2, 25))
    R = rng.random((rooms, machines))
    if seed % 2:  # a coarse grid makes many exact distance ties
        R = np.round(R * 4) / 4
    R[rng.random(R.shape) < rng.uniform(0.0, 0.6)] = NAN
    p_min = int(rng.integers(1, 4))
    shrink = (0.0, 0.5, 5.0)[seed % 3]
    for k in (1, 3, 10):
        pred = KnnPredictor(R, k, p_min, shrink=shrink)
        for _ in range(5):
            obs = rng.random(machines)
            if seed % 2:
                obs = np.round(obs * 4) / 4
            obs[rng.random(machines) < rng.uniform(0.2, 1.0)] = NAN
            exclude = int(rng.integers(-1, rooms))
            got = pred.predict(obs, exclude=exclude)
            ref = predict_reference(R, obs, k, p_min, shrink, exclude)
            assert got.neighbours.tolist() == ref.neighbours.tolist()
            np.testing.assert_allclose(got.mean, ref.mean, rtol=0, atol=1e-12)
            np.testing.assert_allclose(got.var, ref.var, rtol=0, atol=1e-12)
            # where two neighbours rate a machine, the kernels' sums are the twin's, bit for bit
            # (elsewhere the fallback is numpy's column statistic, summed pairwise)
            rated = (~np.isnan(R[ref.neighbours])).sum(axis=0) >= 2
            np.testing.assert_array_equal(got.mean[rated], ref.mean[rated])
            np.testing.assert_array_equal(got.var[rated], ref.var[rated])


def test_predictor_copies_and_freezes_the_matrix() -> None:
    R = R4.copy()
    p = KnnPredictor(R, k=2)
    R[:] = 0.0
    np.testing.assert_allclose(p.column_mean, COL_MEAN, atol=1e-12)
    assert not p.ratings.flags.writeable


@pytest.mark.parametrize(
    ("R", "obs", "k", "min_overlap", "message"),
    [
        (R4, np.zeros(2), 2, 1, "obs must have shape (3,), got (2,)"),
        (R4, OBS, 0, 1, "k must be >= 1, got 0"),
        (R4, OBS, 2, 0, "min_overlap must be >= 1, got 0"),
        (np.zeros(3), OBS, 2, 1, "R must be 2-D (rooms, machines), got shape (3,)"),
        (np.array([[np.inf, 0.0, 0.0]]), OBS, 1, 1,
         "R must not contain infinities (use NaN for missing ratings)"),
        (R4, np.array([np.inf, NAN, NAN]), 1, 1,
         "obs must not contain infinities (NaN marks unmeasured machines)"),
    ],
)  # fmt: skip
def test_rejects_bad_input(
    R: np.ndarray, obs: np.ndarray, k: int, min_overlap: int, message: str
) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        predict(R, obs, k, min_overlap)


def test_room_scale_brings_out_of_range_rooms_to_the_database_level() -> None:
    rng = np.random.default_rng(3)
    levels = np.linspace(0.6, 1.4, 80)
    R = np.clip(levels[:, None] * (0.3 + 0.3 * rng.random(10)) + 0.01 * rng.random((80, 10)), 0, 1)
    plain = KnnPredictor(R, 5)
    scaled = KnnPredictor(R, 5, scale=True)
    lo, hi = scaled.level_range
    assert 0.6 < lo < 0.7 < 1.0 < 1.3 < hi < 1.4
    room = R[40].copy()  # a room of middle level
    obs = np.full(10, np.nan)
    obs[:4] = room[:4]
    # a room within the database's range of levels is predicted as it is
    assert scaled.room_scale(obs) == 1.0
    np.testing.assert_allclose(scaled.predict(obs).mean, plain.predict(obs).mean)
    # the same room at a fifth of the level: predicted on the database's scale, scaled back
    low = obs * 0.2
    f = scaled.room_scale(low)
    assert f == pytest.approx(0.2 * (obs[:4].mean() / R.mean(axis=0)[:4].mean()) / lo, rel=1e-9)
    p = scaled.predict(low)
    q = plain.predict(low / f)
    np.testing.assert_allclose(p.mean, q.mean * f)
    np.testing.assert_allclose(p.var, q.var * f * f)
    assert plain.room_scale(low) == 1.0  # off unless asked for
