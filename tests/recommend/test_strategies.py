"""The paper's strategies against hand-worked cases, the shared helpers, and the registry."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from recommend import (
    STRATEGIES,
    Neo,
    NeoParams,
    Recommender,
    RoomHistory,
    Strategy,
    Ucb,
    make_strategy,
)
from recommend._neo import neo_blend
from recommend.base import argmax_random, bonus
from tests.recommend.cases import CASE_A, LN7, predictor


def test_case_a_prediction() -> None:
    h = RoomHistory.from_trials(3, CASE_A)
    pred = predictor().predict(h.means)
    assert pred.neighbours.tolist() == [1, 2]
    np.testing.assert_allclose(pred.mean, [0.5, 0.5, 0.3], atol=1e-12)
    np.testing.assert_allclose(pred.var, [0.02, 0.08, 0.02], atol=1e-12)


def test_bonus_formula() -> None:
    np.testing.assert_allclose(
        bonus(0.5, 7, np.array([1, 4])), 0.5 * np.sqrt(2 * LN7 / np.array([1, 4]))
    )
    assert bonus(1.0, 1, np.array([1]))[0] == 0.0


def test_argmax_random_breaks_ties_uniformly() -> None:
    scores = np.array([0.2, 0.7, 0.1, 0.7])
    picks = {argmax_random(scores, np.random.default_rng(s)) for s in range(40)}
    assert picks == {1, 3}
    assert argmax_random(np.array([0.1, 0.3]), np.random.default_rng(0)) == 1


def test_random_search_never_repeats_before_all_tried() -> None:
    s = make_strategy("random")
    rng = np.random.default_rng(3)
    h = RoomHistory(5)
    firsts = []
    for _ in range(15):
        arm = s.choose(h, rng).arm
        firsts.append(arm)
        h.update(arm, 0.5)
        assert h.counts.max() - h.counts.min() <= 1
    assert sorted(firsts[:5]) == [0, 1, 2, 3, 4]
    assert sorted(firsts[5:10]) == [0, 1, 2, 3, 4]
    assert firsts[:5] != firsts[5:10]  # a new random order (true for this seed)
    first = {s.choose(RoomHistory(4), np.random.default_rng(i)).arm for i in range(60)}
    assert first == {0, 1, 2, 3}


def test_ucb_tries_every_machine_first() -> None:
    s = make_strategy("ucb", c=1.0)
    rng = np.random.default_rng(0)
    h = RoomHistory(4)
    for _ in range(4):
        choice = s.choose(h, rng)
        assert h.counts[choice.arm] == 0
        assert choice.score == 0.0
        h.update(choice.arm, 0.9)  # a good result must not stop the first round
    assert h.counts.tolist() == [1, 1, 1, 1]


def test_ucb_hand_worked() -> None:
    # m0: 0.5, 0.7 -> mu 0.6, sigma sqrt(0.02); m1: 0.65 -> sigma 0; m2: 0.3, 0.5, 0.4 -> 0.4, 0.1.
    # t = 7, n = [2, 1, 3]. c = 0.01: bonus = 0.01 sqrt(2 ln 7 / n) = [0.013950, 0.019727, 0.011390]
    # scores: 0.6 + 0.141421 + 0.013950 = 0.755371; 0.65 + 0 + 0.019727 = 0.669727;
    # 0.4 + 0.1 + 0.011390 = 0.511390 -> m0.
    h = RoomHistory.from_trials(3, [(0, 0.5), (1, 0.65), (2, 0.3), (0, 0.7), (2, 0.5), (2, 0.4)])
    got = Ucb().choose(h, np.random.default_rng(0))
    assert got.arm == 0
    assert got.score == pytest.approx(0.6 + math.sqrt(0.02) + 0.01 * math.sqrt(LN7), abs=1e-12)
    assert got.predicted_mean == pytest.approx(0.6, abs=1e-12)
    assert got.predicted_sd == pytest.approx(math.sqrt(0.02), abs=1e-12)
    # c = 1: 0.6 + 0.1414 + 1.3950 = 2.1364; 0.65 + 1.9727 = 2.6227; 0.5 + 1.1390 = 1.6390 -> m1.
    got = make_strategy("ucb", c=1.0).choose(h, np.random.default_rng(0))
    assert got.arm == 1
    assert got.score == pytest.approx(0.65 + math.sqrt(2 * LN7), abs=1e-12)


def test_recommender_hand_worked() -> None:
    # Case A. bonus (t = 7, n = [2, 4, 3]) = 0.01 sqrt(2 ln 7 / n) = [0.013950, 0.009864, 0.011390]
    # scores: 0.5 + sqrt(0.02) + 0.013950 = 0.655371; 0.5 + sqrt(0.08) + 0.009864 = 0.792707;
    # 0.3 + sqrt(0.02) + 0.011390 = 0.452811 -> m1 (the recommender ignores m1's own 0.42).
    h = RoomHistory.from_trials(3, CASE_A)
    got = Recommender(predictor=predictor()).choose(h, np.random.default_rng(0))
    assert got.arm == 1
    assert got.score == pytest.approx(0.5 + math.sqrt(0.08) + 0.01 * math.sqrt(LN7 / 2), abs=1e-12)
    assert got.predicted_mean == pytest.approx(0.5, abs=1e-12)
    assert got.predicted_sd == pytest.approx(math.sqrt(0.08), abs=1e-12)


def test_recommender_first_trial_uses_database_stats() -> None:
    # t = 1: bonus 0 (ln 1 = 0; n starts at 1, so no division by zero).
    # scores 0.5 + sqrt(var): m0 and m2 tie at 0.5 + sqrt(0.2/3) = 0.758199; m1 0.663299.
    s = Recommender(predictor=predictor())
    picks = {s.choose(RoomHistory(3), np.random.default_rng(i)).arm for i in range(30)}
    assert picks == {0, 2}
    got = s.choose(RoomHistory(3), np.random.default_rng(0))
    assert got.score == pytest.approx(0.5 + math.sqrt(0.2 / 3), abs=1e-12)


def test_neo_blend_values() -> None:
    # Case A, noise_floor 0.01.
    # m0: one measurement -> the prediction, 0.5 and 0.02.
    # m1: s_m^2 = max(0.0004, 0.01) / 3 = 0.01/3; s_p^2 = 0.08;
    #   alpha = 0.08 / (0.08 + 0.01/3) = 0.96
    #   mu_b = 0.96 * 0.42 + 0.04 * 0.5 = 0.4232; s_b^2 = 0.9216 * 0.01/3 + 0.0016 * 0.08 = 0.0032.
    # m2: s_m^2 = max(0.02, 0.01) / 2 = 0.01; s_p^2 = 0.02; alpha = 2/3
    #   mu_b = 2/3 * 0.2 + 1/3 * 0.3 = 0.7/3; s_b^2 = 4/9 * 0.01 + 1/9 * 0.02 = 0.06/9.
    h = RoomHistory.from_trials(3, CASE_A)
    mu_b, var_b = neo_blend(np.array([0.5, 0.5, 0.3]), np.array([0.02, 0.08, 0.02]), h, 0.01)
    np.testing.assert_allclose(mu_b, [0.5, 0.4232, 0.7 / 3], atol=1e-12)
    np.testing.assert_allclose(var_b, [0.02, 0.0032, 0.06 / 9], atol=1e-12)


def test_neo_hand_worked() -> None:
    # Case A. scores mu_b + s_b + bonus: m0 0.5 + 0.141421 + 0.013950 = 0.655371;
    # m1 0.4232 + 0.056569 + 0.009864 = 0.489633; m2 0.233333 + 0.081650 + 0.011390 = 0.326373
    # -> m0, whose single measurement leaves it at the prediction (unlike the recommender's m1).
    h = RoomHistory.from_trials(3, CASE_A)
    got = Neo(predictor=predictor()).choose(h, np.random.default_rng(0))
    assert got.arm == 0
    assert got.score == pytest.approx(0.5 + math.sqrt(0.02) + 0.01 * math.sqrt(LN7), abs=1e-12)
    assert got.predicted_mean == pytest.approx(0.5, abs=1e-12)
    assert got.predicted_sd == pytest.approx(math.sqrt(0.02), abs=1e-12)


def test_neo_with_fewer_than_two_measurements_is_the_recommender() -> None:
    h = RoomHistory.from_trials(3, [(0, 0.3), (2, 0.6)])
    p = predictor()
    rng = np.random.default_rng
    assert Neo(predictor=p).choose(h, rng(1)) == Recommender(predictor=p).choose(h, rng(1))


def test_neo_noise_floor_matters() -> None:
    # m0 measured 3 times with zero spread; neighbours q0, q1 predict 0.3 with var 0.02.
    # floor 1e-6: s_m^2 = 1e-6/3, alpha ~ 1, s_b^2 ~ 3.3e-7; floor 0.01: s_m^2 = 0.01/3,
    # alpha = 0.02 / (0.02 + 0.01/3) = 6/7, s_b^2 = alpha * s_m^2 = 0.02/7.
    h = RoomHistory.from_trials(3, [(0, 0.3)] * 3)
    pred = predictor().predict(h.means)
    assert pred.var[0] == pytest.approx(0.02, abs=1e-12)
    _, var_lo = neo_blend(pred.mean, pred.var, h, 1e-6)
    _, var_hi = neo_blend(pred.mean, pred.var, h, 0.01)
    assert var_lo[0] < 1e-6
    assert var_hi[0] == pytest.approx(0.02 / 7, abs=1e-12)


def test_choose_is_pure() -> None:
    h = RoomHistory.from_trials(3, CASE_A)
    p = predictor()
    for name in STRATEGIES:
        s = make_strategy(name, p)
        a = s.choose(h, np.random.default_rng(5))
        b = s.choose(h, np.random.default_rng(5))
        assert a == b, name
        assert h.total == len(CASE_A)


def test_registry_and_factory() -> None:
    assert set(STRATEGIES) >= {"random", "ucb", "recommender", "neo", "thompson", "latent"}
    for name, cls in STRATEGIES.items():
        assert cls.name == name
        assert issubclass(cls, Strategy)
    s = make_strategy("neo", predictor(), c=0.5, noise_floor=0.02)
    assert s.params == NeoParams(c=0.5, noise_floor=0.02)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.params.c = 1.0
    # One measured run-to-run variance feeds every strategy that models noise.
    for name in ("neo", "thompson", "latent", "gaussian"):
        assert make_strategy(name, predictor(), noise_floor=0.02).params.noise_floor == 0.02


KNOWN = "gaussian, latent, mixture, neo, neo-map, random, recommender, thompson, ucb"


@pytest.mark.parametrize(
    ("name", "params", "needs", "message"),
    [
        ("nope", {}, False, f"unknown strategy 'nope' (known: {KNOWN})"),
        ("ucb", {"c": -1.0}, False, "bad parameters for 'ucb': c must be >= 0, got -1.0"),
        ("ucb", {"gamma": 1.0}, False,
         "bad parameters for 'ucb': gamma: unexpected keyword argument"),
        ("neo", {"noise_floor": 0.0}, False,
         "bad parameters for 'neo': noise_floor must be > 0, got 0.0"),
        ("neo", {"c": float("inf")}, False, "bad parameters for 'neo': c must be finite, got inf"),
        ("neo", {"c": "0.5"}, False, "bad parameters for 'neo': c must be a number, got '0.5'"),
        ("recommender", {}, True, "strategy 'recommender' needs a predictor"),
    ],
)  # fmt: skip
def test_factory_rejects(name: str, params: dict[str, object], needs: bool, message: str) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        make_strategy(name, None if needs else predictor(), **params)


def test_machine_count_mismatch_is_refused() -> None:
    with pytest.raises(ValueError, match=r"^history has 5 machines, the predictor 3$"):
        make_strategy("neo", predictor()).choose(RoomHistory(5), np.random.default_rng(0))
