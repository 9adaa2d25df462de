"""``thompson``: Thompson sampling on the Neo blend, an experiment beyond the paper.

Each trial, draw every machine's mean from N(mu_b, s_b^2) (``neo_blend`` of the kNN prediction
and the room's own measurements) and run the largest draw. It needs no exploration scale: a
machine is retried in proportion to the chance that it is the best, which the UCB bonus only
approximates. In practice it keeps sampling near-best machines whose blend is still wide, and
within a few hundred trials that exploration costs more than it earns: it stays behind ``neo``
(``docs/results``). Kept as a registered baseline.
"""

from __future__ import annotations

import numpy as np
from pydantic.dataclasses import dataclass

from recommend._neo import neo_blend
from recommend._params import PARAMS_CONFIG, Params, RunVariance
from recommend.base import Choice, Strategy, choose_max
from recommend.history import RoomHistory


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class ThompsonParams(Params):
    """noise_floor: the floor under the variance of one run, as in ``NeoParams``."""

    noise_floor: RunVariance = 0.01


class ThompsonNeo(Strategy[ThompsonParams]):
    """Thompson sampling on the Neo blend (see the module doc)."""

    name = "thompson"
    params_type = ThompsonParams
    needs_predictor = True

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """The argmax of one draw per machine from N(mu_b, s_b^2)."""
        pred = self._knn(history)
        mu_b, var_b = neo_blend(pred.mean, pred.var, history, self.params.noise_floor)
        s_b = np.sqrt(var_b)
        return choose_max(mu_b + s_b * rng.standard_normal(mu_b.size), mu_b, s_b, rng)
