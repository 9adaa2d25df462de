"""Every strategy on a synthetic fleet: the paper's ordering, and ours against the Neo-Bandit.

World: 300 training rooms x 40 machines, R = sigmoid(U V' + machine bias) + N(0, 0.1^2) with 10 %
of the ratings missing; 20 held-out rooms, each trial's outcome N(true mean, 0.1^2); 100 trials.
The margins asserted held on each of 10 world seeds (gaussian / neo between 0.54 and 0.86,
latent / neo between 0.71 and 1.15), so they test behaviour, not one lucky draw.
"""

from __future__ import annotations

import pytest

from recommend import STRATEGIES, KnnPredictor, make_strategy
from tests.recommend.synthetic import make_world, run_regret

pytestmark = pytest.mark.slow  # 18,000 decisions


@pytest.fixture(scope="module")
def regret() -> dict[str, float]:
    """Mean average accumulated fractional regret after 100 trials, per strategy."""
    world = make_world(0)
    predictor = KnnPredictor(world.R, k=15)
    return {
        name: float(run_regret(make_strategy(name, predictor), world, 100, seed=1).mean())
        for name in STRATEGIES
    }


def test_recommenders_beat_ucb_and_random(regret: dict[str, float]) -> None:
    for good in ("recommender", "neo"):
        for bad in ("ucb", "random"):
            assert regret[good] < regret[bad], (good, bad, regret)
    assert regret["ucb"] < regret["random"]


def test_gaussian_beats_neo_on_low_rank_ratings(regret: dict[str, float]) -> None:
    assert regret["gaussian"] < regret["neo"], regret


def test_latent_is_on_a_par_with_neo(regret: dict[str, float]) -> None:
    assert regret["latent"] < 1.25 * regret["neo"], regret


def test_thompson_beats_ucb_but_not_neo(regret: dict[str, float]) -> None:
    assert regret["neo"] < regret["thompson"] < regret["ucb"], regret
