"""The strategies' parameters: each rule stated once, as a type, for the strategies and the config.

A strategy's parameters are a frozen pydantic dataclass (strict: numbers only, no unknown
fields) whose fields take the types below; ``RecommenderConfig`` declares its fields of the same
names with the same types, so a value is checked by one rule wherever it is set.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import ConfigDict, Field, ValidationError
from pydantic.dataclasses import dataclass

ExplorationScale = Annotated[float, Field(ge=0, allow_inf_nan=False)]
"""c of the bonus c * sqrt(2 ln t / n_m)."""
RunVariance = Annotated[float, Field(gt=0, allow_inf_nan=False)]
"""noise_floor: the variance of one run about the room's mean coverage (or the floor under it)."""
RatingVariance = Annotated[float | None, Field(ge=0, allow_inf_nan=False)]
"""rating_noise_var: the variance of one rating in R (None: the run variance)."""
Bandwidth = Annotated[float, Field(ge=0, allow_inf_nan=False)]
"""bandwidth: the latent kernel's share of the covariance between machines."""
Share = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
"""weight: a share in [0, 1]."""
GateLevel = Annotated[float, Field(gt=0, allow_inf_nan=False)]
"""map_gate: the mean squared standardised residual beyond which the prior is contradicted."""
MapNeighbours = Annotated[float, Field(ge=1, allow_inf_nan=False)]
"""map_k: neighbours in feature space (a number, rounded down)."""
PseudoCount = Annotated[float, Field(gt=0, allow_inf_nan=False)]
"""map_trust: pseudo-machines on which the map prior is taken to agree with the room."""
EvidenceSlack = Annotated[float, Field(ge=0, allow_inf_nan=False)]
"""map_evidence: nats by which the database's mean may explain a room better than its map."""

PARAMS_CONFIG = ConfigDict(extra="forbid", strict=True)
"""The pydantic configuration every parameter dataclass takes."""


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class Params:
    """Base of the frozen parameter objects (pydantic validates them on construction)."""


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class NoParams(Params):
    """Parameters of a strategy that has none."""


@dataclass(frozen=True, slots=True, config=PARAMS_CONFIG)
class ExplorationParams(Params):
    """The exploration scale c of bonus_m = c * sqrt(2 ln t / n_m) (SPEC: default 0.01)."""

    c: ExplorationScale = 0.01


_RULES = {
    "greater_than_equal": ">= {ge:g}",
    "greater_than": "> {gt:g}",
    "less_than_equal": "<= {le:g}",
    "finite_number": "finite",
    "float_type": "a number",
}


def describe(exc: ValidationError) -> str:
    """A validation error on one line, each field by name: ``c must be >= 0, got -1``."""
    parts = []
    for e in exc.errors(include_url=False):
        field = ".".join(str(p) for p in e["loc"])
        rule = _RULES.get(e["type"])
        if rule is None:
            parts.append(f"{field}: {e['msg'].lower()}")
        else:
            parts.append(f"{field} must be {rule.format(**e.get('ctx', {}))}, got {e['input']!r}")
    return "; ".join(parts)
