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

from recommend._choice import thompson_ties
from recommend._params import PARAMS_CONFIG, Params, RunVariance
from recommend.base import Choice, Strategy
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
        """The argmax of one draw per machine from N(mu_b, s_b^2), ties with rng: one kernel
        (``_choice.thompson_ties``) for the blend, the draws' scores and their argmax."""
        pred = self._knn(history)
        M = pred.mean.shape[0]
        z = np.asarray(rng.standard_normal(M), dtype=np.float64)
        mu_b, s_b, scores, ties = np.empty(M), np.empty(M), np.empty(M), history.scratch
        k = thompson_ties(
            pred.mean, pred.var, history.counts, history.means, history.variances,
            self.params.noise_floor, z, mu_b, s_b, scores, ties,
        )  # fmt: skip
        if k == 0:
            raise ValueError("scores contain NaN")
        arm = int(ties[0] if k == 1 else ties[rng.integers(k)])
        return Choice(arm, float(scores[arm]), float(mu_b[arm]), float(s_b[arm]))
