"""The recommender's configuration: one frozen, validated object that the server and every
offline job (``evaluate``, ``fleet-learning``, ``demo``) take, with the same defaults.

Every parameter of every registered strategy is a field here, of the same type, so one rule
checks it wherever it is set (tests keep it so); so are the kNN's settings, the rule by which a
fleet room joins R and the seed of the decisions. Where each default
comes from is said at the field and in ``docs/results``. ``build_strategy`` turns a strategy's
name and the configuration (and a room's own overrides) into the strategy: the one place that
decides which parameters a strategy takes.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from formats import UserError
from recommend._params import (
    Bandwidth,
    EvidenceSlack,
    ExplorationScale,
    GateLevel,
    MapNeighbours,
    PseudoCount,
    RatingVariance,
    RunVariance,
    Share,
)

if TYPE_CHECKING:  # the kNN's kernels are imported by what predicts, not by what configures
    from recommend.base import Choice, Strategy
    from recommend.history import RoomHistory
    from recommend.knn import KnnPredictor


class ConfigError(UserError):
    """A configuration that cannot run (the message names the field)."""


class RecommenderConfig(BaseModel):
    """What the recommender runs: strategy, kNN, exploration, noise, the fleet's joining rule."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    strategy: str = Field(
        "neo", description="strategy of a room no operator has set one for (any registered one)"
    )
    k: int = Field(
        50, ge=1, description="neighbours of the kNN (tuned on training rooms: docs/results/paper)"
    )
    min_overlap: int = Field(
        10,
        ge=1,
        description="machines a neighbour must share with the room, or all the room has measured "
        "if fewer (docs/results/fleet)",
    )
    overlap_shrink: float = Field(
        5.0,
        ge=0,
        description="pseudo-machines pulling a neighbour's distance towards the typical one: "
        "neighbours that share few machines count as farther (docs/results/fleet)",
    )
    knn_candidates: int = Field(
        0,
        ge=0,
        description="0: the kNN scores every room of R (exact); N: for a room that measured more "
        "than 8 machines, an approximate index takes the N rooms nearest in R's low-rank "
        "embedding, screens them on a one-byte copy of R and scores the best with the exact "
        "distance (for R of 100,000s of rooms: docs/results/knn)",
    )
    scale_rooms: bool = Field(
        True, description="bring rooms outside R's coverage-level range to it before the kNN"
    )
    c: ExplorationScale = Field(
        0.0, description="exploration scale of the bandits (tuned: docs/results/paper)"
    )
    noise_floor: RunVariance = Field(
        0.024, description="floor under a machine's run variance (measured on training rooms)"
    )
    rating_noise_var: RatingVariance = Field(
        None, description="gaussian/latent/mixture: noise in R's cells (None: estimated)"
    )
    bandwidth: Bandwidth = Field(0.1, description="latent: the kernel's bandwidth")
    weight: Share = Field(
        0.5, description="mixture: the Gaussian posterior's share of the prediction"
    )
    map_weight: Share = Field(
        0.5, description="neo-map: the map prior's share of its precision (0: the plain Neo)"
    )
    map_gate: GateLevel = Field(
        16.0, description="neo-map: mean squared standardised residual of the room's measurements "
        "against the map prior beyond which the prior is off",
    )  # fmt: skip
    map_k: MapNeighbours = Field(20.0, description="neo-map: rooms nearest in feature space")
    map_trust: PseudoCount = Field(
        1.0, description="neo-map: pseudo-machines on which the prior agrees with the room; "
        "below the gate, its variance grows with the room's residuals against it",
    )  # fmt: skip
    map_evidence: EvidenceSlack = Field(
        1e6, description="neo-map: nats by which the database's mean may explain the room's "
        "measurements better than the map prior before the prior's weight falls",
    )  # fmt: skip
    fleet_join_min: int = Field(
        30, ge=1, description="machines a fleet room must have measured to join R"
    )
    seed: int = Field(
        0, ge=0, description="seed of the decisions (each from the seed, the room and the trial)"
    )

    @field_validator("strategy")
    @classmethod
    def _known(cls, name: str) -> str:
        from recommend.strategies import strategy_class

        strategy_class(name)
        return name

    def predictor(self, R: Any) -> KnnPredictor:
        """The kNN predictor over ``R`` with this configuration's kNN settings."""
        from recommend.knn import KnnPredictor

        return KnnPredictor(
            R, self.k, self.min_overlap, scale=self.scale_rooms, shrink=self.overlap_shrink,
            candidates=self.knn_candidates,
        )  # fmt: skip

    def params_for(self, name: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """The parameters strategy ``name`` takes: its fields from here, then ``overrides``."""
        from recommend.strategies import strategy_class

        names = [f.name for f in dataclasses.fields(strategy_class(name).params_type)]
        params = {n: getattr(self, n) for n in names}
        for key, value in (overrides or {}).items():
            if key not in names:
                raise ValueError(f"{name} takes no parameter {key!r} (it takes: {names or 'none'})")
            params[key] = value
        return params

    def check_overrides(self, name: str, overrides: dict[str, Any] | None) -> None:
        """ValueError unless strategy ``name`` builds with a room's ``overrides`` of its params."""
        from recommend.strategies import make_params

        make_params(name, self.params_for(name, overrides))

    def check_library(self, machines: int) -> None:
        """ConfigError if a ``min_overlap`` the user set asks neighbours to share more machines
        than the library has. The default is valid on every library: the kNN asks for at most
        the machines the room has measured, so an unset ``min_overlap`` above the library's size
        acts as the library's size."""
        if "min_overlap" in self.model_fields_set and 0 < machines < self.min_overlap:
            raise ConfigError(
                f"min_overlap (--min-overlap, FLEETREC_RECOMMENDER__MIN_OVERLAP): "
                f"{self.min_overlap} is more than the library's {machines} machines"
            )

    def decision_rng(self, room: str, trial: int) -> np.random.Generator:
        """The random stream of trial ``trial`` of room ``room``: the same served or evaluated.

        It is ``formats.stream(seed, trial, room)``, drawn in numba (``recommend._stream``) and
        seeded on its first draw: most decisions draw nothing, random search one integer."""
        return cast("np.random.Generator", _decision_stream()(self.seed, trial, room))

    def check_strategies(self) -> None:
        """Build every registered strategy's parameters (ValueError naming the bad one)."""
        from recommend.strategies import STRATEGIES

        for name in STRATEGIES:
            self.check_overrides(name, None)


@functools.cache
def _decision_stream() -> type:
    """``recommend._stream.DecisionStream``, imported on the first decision (it loads numba)."""
    from recommend._stream import DecisionStream

    return DecisionStream


def build_strategy(
    name: str,
    config: RecommenderConfig,
    predictor: KnnPredictor | None,
    overrides: dict[str, Any] | None = None,
) -> Strategy[Any]:
    """The strategy ``name`` with the configuration's parameters (and a room's ``overrides``)."""
    from recommend.strategies import make_strategy

    return make_strategy(name, predictor, **config.params_for(name, overrides))


def decide(
    strategy: Strategy[Any], config: RecommenderConfig, room: str, trial: int,
    history: RoomHistory,
) -> Choice:  # fmt: skip
    """Trial ``trial`` of room ``room``: the choice the server serves and the experiment runs."""
    return strategy.choose(history, config.decision_rng(room, trial))
