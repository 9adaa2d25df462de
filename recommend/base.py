"""The strategy interface, what a strategy answers, and the arithmetic strategies share (SPEC IV-E).

``Strategy`` is the interface every strategy has; ``IndexStrategy`` is the one most of them are:
an estimate (mean, variance) of every machine on this room, and the argmax of the index
mean + sd + bonus_m over it, chosen by ``choose_max``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from recommend._choice import index_ties, least_tried
from recommend._params import ExplorationParams, NoParams, Params
from recommend.history import RoomHistory
from recommend.knn import FloatArray, KnnPredictor, Prediction


@dataclass(frozen=True, slots=True)
class Choice:
    """A strategy's pick: the machine, the index it maximised, and its estimate for that machine.

    ``score`` is 0.0 for picks made without an index (random search, UCB's first round);
    ``predicted_mean``/``predicted_sd`` are the strategy's estimate of the picked machine's
    coverage on this room, or None if it has none.
    """

    arm: int
    score: float
    predicted_mean: float | None = None
    predicted_sd: float | None = None


P = TypeVar("P", bound=Params)
X = TypeVar("X", bound=ExplorationParams)


class Strategy(ABC, Generic[P]):
    """A policy choosing the next machine for one room: ``choose(history, rng) -> Choice``.

    Built from its frozen parameters and, if ``needs_predictor``, the kNN predictor over the
    database (what a strategy computes once per predictor it does in ``prepare``). ``choose`` is
    a pure function of (history, rng): no state is kept between calls, so the trial number is
    t = history.total + 1. Ties between equal scores break with rng.
    """

    name: ClassVar[str]
    params_type: ClassVar[type[Params]] = NoParams
    needs_predictor: ClassVar[bool] = False
    needs_maps: ClassVar[bool] = False
    """Whether ``choose`` reads the room's map features (``RoomHistory.features``)."""

    def __init__(self, params: P | None = None, predictor: KnnPredictor | None = None) -> None:
        if params is None:
            params = self.params_type()  # type: ignore[assignment]
        if not isinstance(params, self.params_type):
            raise TypeError(f"{self.name} takes {self.params_type.__name__}, got {params!r}")
        self.params: P = params
        self.predictor = predictor
        if self.needs_predictor:
            if predictor is None:
                raise ValueError(f"strategy {self.name!r} needs a predictor")
            self.prepare(predictor)

    def prepare(self, predictor: KnnPredictor) -> None:
        """The work done once per predictor (nothing unless a strategy needs it)."""

    def _predictor(self, history: RoomHistory) -> KnnPredictor:
        """The predictor, checked against the history's number of machines."""
        assert self.predictor is not None
        if self.predictor.n_machines != history.n_machines:
            raise ValueError(
                f"history has {history.n_machines} machines, the predictor "
                f"{self.predictor.n_machines}"
            )
        return self.predictor

    def _knn(self, history: RoomHistory) -> Prediction:
        """The kNN prediction from the room's measured means, never with its own row of R."""
        return self._predictor(history).predict_measured(history.means, history.own_row)

    @abstractmethod
    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """The machine to run on trial history.total + 1."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


class IndexStrategy(Strategy[X]):
    """The argmax of mean + sd + bonus_m over an estimate of every machine (SPEC's bandits).

    A subclass gives ``estimate(history) -> (mean, variance)``; the bonus counts n_m =
    ``prior_count`` + times chosen (1 for the recommender-based bandits). The Choice reports the
    picked machine's index, mean and sd.
    """

    prior_count: ClassVar[int] = 1

    @abstractmethod
    def estimate(self, history: RoomHistory) -> tuple[FloatArray, FloatArray]:
        """Mean and variance of every machine's coverage on this room."""

    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """The argmax of the index (ties at random)."""
        mean, var = self.estimate(history)
        return choose_index(mean, var, history, self.prior_count, self.params.c, rng)


def choose_index(
    mean: FloatArray, var: FloatArray, history: RoomHistory, prior_count: int, c: float,
    rng: np.random.Generator,
) -> Choice:  # fmt: skip
    """The argmax of mean + sd + bonus_m (n_m = counts + ``prior_count``), ties with rng: one
    kernel (``_choice.index_ties``) for what ``choose_max`` of the index's array does."""
    counts = history.counts
    two_log_t = 2.0 * math.log(history.total + 1)
    ties = history.scratch
    k = index_ties(mean, var, counts, prior_count, c, two_log_t, ties)
    if k == 0:
        raise ValueError("scores contain NaN")
    arm = int(ties[0] if k == 1 else ties[rng.integers(k)])
    mu, sd = float(mean[arm]), math.sqrt(float(var[arm]))
    score = mu + sd + c * math.sqrt(two_log_t / float(counts[arm] + prior_count))
    return Choice(arm, score, mu, sd)


def choose_max(
    scores: FloatArray, mean: FloatArray, sd: FloatArray, rng: np.random.Generator
) -> Choice:
    """The machine of the largest score (ties with rng), with its score, mean and sd."""
    arm = argmax_random(scores, rng)
    return Choice(arm, float(scores[arm]), float(mean[arm]), float(sd[arm]))


def argmax_random(scores: FloatArray, rng: np.random.Generator) -> int:
    """Index of the largest score, ties broken uniformly with rng (no draw without a tie)."""
    best = np.flatnonzero(scores == scores.max())
    if best.size == 0:
        raise ValueError("scores contain NaN")
    return int(best[0] if best.size == 1 else best[rng.integers(best.size)])


def uniform_among(mask: NDArray[np.bool_], rng: np.random.Generator) -> int:
    """A uniformly random index where ``mask`` is true."""
    cands = np.flatnonzero(mask)
    return int(cands[rng.integers(cands.size)])


def least_tried_arm(history: RoomHistory, rng: np.random.Generator) -> int:
    """``uniform_among(counts == counts.min(), rng)``, the candidates found by one kernel."""
    cands = history.scratch
    k = least_tried(history.counts, cands)
    return int(cands[rng.integers(k)])


def bonus(c: float, t: int, n: NDArray[Any]) -> FloatArray:
    """bonus_m = c * sqrt(2 ln t / n_m)."""
    out: FloatArray = c * np.sqrt(2.0 * math.log(t) / np.asarray(n, dtype=np.float64))
    return out
