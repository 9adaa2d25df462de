"""The kNN's leave-one-room-out curve over k, with which tuning shows what RMSE would choose."""

from __future__ import annotations

import numpy as np

from fleetrec.experiment.tune import choose_k, leave_one_out_curve
from tests.recommend.synthetic import make_world

NAN = np.nan


def test_leave_one_out_hand_worked() -> None:
    # Constant rows, so whichever machine is revealed the numbers are the same.
    # Held out 0 (value 0): rooms 1 (dist 1), 2 (dist 0.2); k=1 predicts 0.2, error 0.2;
    #   baseline mean(1, 0.2) = 0.6, error 0.6.
    # Held out 1 (value 1): rooms 0 (1), 2 (0.8) -> 0.2, error 0.8; baseline 0.1, error 0.9.
    # Held out 2 (value 0.2): rooms 0 (0.2), 1 (0.8) -> 0, error 0.2; baseline 0.5, error 0.3.
    # RMSE k=1: sqrt((0.04 + 0.64 + 0.04) / 3) = sqrt(0.24); baseline sqrt(1.26 / 3) = sqrt(0.42).
    # k=2 predicts the baseline.
    R = np.array([[0.0, 0.0], [1.0, 1.0], [0.2, 0.2]])
    curve = leave_one_out_curve(R, [1, 2], (1,), rng=np.random.default_rng(0))
    np.testing.assert_allclose(curve["rmse"][:, 0], [np.sqrt(0.24), np.sqrt(0.42)], atol=1e-12)
    np.testing.assert_allclose(curve["baseline"], [np.sqrt(0.42)], atol=1e-12)
    assert curve["cells"].tolist() == [3]
    assert choose_k(curve) == 1


def test_leave_one_out_on_low_rank_data_beats_the_mean() -> None:
    world = make_world(0, train_rooms=200, machines=30)
    ks = [1, 5, 15, 40]
    curve = leave_one_out_curve(world.R, ks, (1, 3, 10), rng=np.random.default_rng(1), rooms=40)
    assert curve["rmse"].shape == (4, 3)
    assert curve["rooms"].size == 40
    assert (curve["cells"] > 0).all()
    best = choose_k(curve)
    assert best in (5, 15, 40)
    row = curve["rmse"][ks.index(best)]
    assert (row[1:] < curve["baseline"][1:]).all()
    assert row[-1] < row[0]  # more revealed machines, better predictions


def test_leave_one_out_skips_rooms_with_too_few_ratings() -> None:
    R = np.array([[0.1, 0.2, NAN], [0.3, 0.4, 0.5], [0.2, NAN, NAN]])
    curve = leave_one_out_curve(R, [1], (1, 2), rng=np.random.default_rng(0), rooms=[0, 1, 2])
    # n=1: room 0 predicts 1 cell, room 1 predicts 2, room 2 (one rating) none.
    # n=2: only room 1 (three ratings) predicts 1 cell.
    assert curve["cells"].tolist() == [3, 1]
