"""``thompson``: Thompson sampling on the Neo blend, an experiment beyond the paper.

Each trial, draw every machine's mean from N(mu_b, s_b^2) (``base.neo_blend`` of the kNN
prediction and the room's own measurements) and run the largest draw. It needs no exploration
scale: a machine is retried in proportion to the chance that it is the best, which the UCB bonus
only approximates. Measured (synthetic tests, noise sd 0.1, 300 trials): clearly worse than
``neo`` (average accumulated regret 0.044 against 0.014 on a rank-3 world, 0.090 against 0.020
on a rank-6 one): it keeps sampling near-best machines whose blend is still wide, and within a
few hundred trials that exploration costs more than it earns. Kept as a registered baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from server.recommend.base import Params, Strategy, argmax_random, neo_blend
from server.recommend.state import Choice, RoomHistory


@dataclass(frozen=True, slots=True)
class ThompsonParams(Params):
    """noise_floor: the floor under the variance of one run, as in ``NeoParams``."""

    noise_floor: float = 0.01

    def check(self) -> None:
        """noise_floor > 0."""
        if self.noise_floor <= 0:
            raise ValueError(f"noise_floor must be > 0, got {self.noise_floor}")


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
        draw = mu_b + s_b * rng.standard_normal(mu_b.size)
        arm = argmax_random(draw, rng)
        return Choice(arm, float(draw[arm]), float(mu_b[arm]), float(s_b[arm]))
