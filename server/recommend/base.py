"""The strategy interface, and the pieces of arithmetic the strategies share (SPEC IV-E)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from server.recommend.knn import FloatArray, KnnPredictor, Prediction
from server.recommend.state import Choice, RoomHistory


@dataclass(frozen=True, slots=True)
class Params:
    """Base of the frozen parameter objects; subclasses validate in ``check``."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float | int) and not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value}")
        self.check()

    def check(self) -> None:
        """Raise ValueError naming the field if a value is out of range."""


@dataclass(frozen=True, slots=True)
class NoParams(Params):
    """Parameters of a strategy that has none."""


@dataclass(frozen=True, slots=True)
class ExplorationParams(Params):
    """The exploration scale c of bonus_m = c * sqrt(2 ln t / n_m) (SPEC: default 0.01)."""

    c: float = 0.01

    def check(self) -> None:
        """c >= 0."""
        if self.c < 0:
            raise ValueError(f"c must be >= 0, got {self.c}")


@dataclass(frozen=True, slots=True)
class NeoParams(ExplorationParams):
    """c, and the floor under the variance of one run (SPEC "Noise"; default 0.01 = sd 0.1)."""

    noise_floor: float = 0.01

    def check(self) -> None:
        """c >= 0, noise_floor > 0."""
        ExplorationParams.check(self)
        if self.noise_floor <= 0:
            raise ValueError(f"noise_floor must be > 0, got {self.noise_floor}")


P = TypeVar("P", bound=Params)


class Strategy(ABC, Generic[P]):
    """A policy choosing the next machine for one room: ``choose(history, rng) -> Choice``.

    Built from its frozen parameters and, if ``needs_predictor``, the kNN predictor over the
    database. ``choose`` is a pure function of (history, rng): no state is kept between calls,
    so the trial number is t = history.total + 1. Ties between equal scores break with rng.
    """

    name: ClassVar[str]
    params_type: ClassVar[type[Params]] = NoParams
    needs_predictor: ClassVar[bool] = False

    def __init__(self, params: P | None = None, predictor: KnnPredictor | None = None) -> None:
        if params is None:
            params = self.params_type()  # type: ignore[assignment]
        if not isinstance(params, self.params_type):
            raise TypeError(f"{self.name} takes {self.params_type.__name__}, got {params!r}")
        if self.needs_predictor and predictor is None:
            raise ValueError(f"strategy {self.name!r} needs a predictor")
        self.params: P = params
        self.predictor = predictor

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
        return self._predictor(history).predict(history.means, exclude=history.own_row)

    @abstractmethod
    def choose(self, history: RoomHistory, rng: np.random.Generator) -> Choice:
        """The machine to run on trial history.total + 1."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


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


def bonus(c: float, t: int, n: NDArray[Any]) -> FloatArray:
    """bonus_m = c * sqrt(2 ln t / n_m)."""
    out: FloatArray = c * np.sqrt(2.0 * math.log(t) / np.asarray(n, dtype=np.float64))
    return out


def neo_blend(
    mu_p: FloatArray, var_p: FloatArray, history: RoomHistory, noise_floor: float
) -> tuple[FloatArray, FloatArray]:
    """SPEC's minimum-variance blend (mu_b, s_b^2) of the prediction and the room's measurements.

    With n_m >= 2: s_m^2 = max(sample variance, noise_floor) / n_m, alpha = s_p^2/(s_p^2+s_m^2),
    mu_b = alpha mu_m + (1-alpha) mu_p, s_b^2 = alpha^2 s_m^2 + (1-alpha)^2 s_p^2; otherwise the
    prediction itself.
    """
    n = history.counts
    two = n >= 2
    mu_b = mu_p.copy()
    var_b = var_p.copy()
    if two.any():
        s_m2 = np.maximum(history.variances[two], noise_floor) / n[two]
        s_p2 = var_p[two]
        alpha = s_p2 / (s_p2 + s_m2)
        mu_b[two] = alpha * history.means[two] + (1.0 - alpha) * mu_p[two]
        var_b[two] = alpha**2 * s_m2 + (1.0 - alpha) ** 2 * s_p2
    return mu_b, var_b
