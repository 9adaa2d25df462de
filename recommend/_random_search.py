"""``random``: random search, the paper's baseline (SPEC "The strategies", 1)."""

from __future__ import annotations

import numpy as np

from recommend._params import NoParams
from recommend.base import Choice, Strategy, least_tried_arm
from recommend.history import RoomHistory


class RandomSearch(Strategy[NoParams]):
    """Random search: a random machine not chosen before; after all, a new random order.

    Implemented as: uniformly among the machines chosen the fewest times.
    """

    name = "random"
    params_type = NoParams

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """A uniformly random machine among the least tried."""
        return Choice(least_tried_arm(history, rng), 0.0)
