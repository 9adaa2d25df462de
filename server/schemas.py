"""Request and response bodies of the API (pydantic), apart from the tables."""

from __future__ import annotations

import datetime as dt
import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.:\-]{0,127}$"
MAX_ID = 2**31 - 1
"""Ids are SQL integers: larger numbers name nothing."""


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RecommendRequest(_In):
    """A robot asks which machine to run next in its room."""

    room_id: str = Field(pattern=ID_PATTERN)


class RecommendResponse(BaseModel):
    """The stored decision."""

    decision_id: str
    room_id: str
    machine_id: int
    trial: int
    strategy: str
    predicted_coverage: float | None
    score: float | None


class ReportCreate(_In):
    """A run's coverage: for a decision, or for a machine the robot chose (with its report id)."""

    coverage: float = Field(ge=0.0, le=1.0)
    decision_id: str | None = Field(None, max_length=64)
    room_id: str | None = Field(None, pattern=ID_PATTERN)
    machine_id: int | None = Field(None, ge=1, le=2**31 - 1)
    report_id: str | None = Field(None, min_length=1, max_length=64)

    @field_validator("coverage")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("coverage must be a finite number in [0, 1]")
        return v

    @model_validator(mode="after")
    def _one_form(self) -> ReportCreate:
        own = (self.room_id, self.machine_id, self.report_id)
        if self.decision_id is not None:
            if any(v is not None for v in own):
                raise ValueError("give either decision_id, or room_id, machine_id and report_id")
        elif any(v is None for v in own):
            raise ValueError("a report needs decision_id, or room_id, machine_id and report_id")
        return self


class TrialRead(BaseModel):
    """A stored trial."""

    trial_id: int
    room_id: str
    machine_id: int
    coverage: float
    decision_id: str | None
    report_id: str | None


class RoomCreate(_In):
    """A new fleet room (its grid is not needed by the server)."""

    room_id: str = Field(pattern=ID_PATTERN)
    strategy: str | None = Field(None, max_length=32)
    meta: dict[str, Any] = Field(default_factory=dict)


class MachineStats(BaseModel):
    """A machine's measured mean and count in a room."""

    machine_id: int
    count: int
    mean: float


class RoomRead(BaseModel):
    """A room, its strategy and what has been measured there."""

    room_id: str
    split: str
    origin: str
    strategy: str
    trials: int
    machines: list[MachineStats] = Field(default_factory=list)
    best_machine_id: int | None = None
    best_estimate: float | None = None
    predicted_regret: float | None = None
    history: list[TrialRead] = Field(default_factory=list)


class StrategyUpdate(_In):
    """An operator sets a room's strategy."""

    strategy: str = Field(max_length=32)
    params: dict[str, float] = Field(default_factory=dict)


class MachineRead(BaseModel):
    """A machine's summary (the document itself is ``GET /machines/{id}``)."""

    machine_id: int
    name: str
    in_library: bool
    sha256: str


class MachineCreate(_In):
    """An operator uploads a state machine (SPEC's ``fleetrec.machine/1`` document)."""

    name: str = Field(pattern=ID_PATTERN)
    machine: dict[str, Any] = Field(description="the machine document, validated before storing")


class TokenCreate(_In):
    """An operator creates a token."""

    role: Literal["robot", "operator"]
    room_ids: list[str] = Field(default_factory=list, max_length=1000)
    label: str | None = Field(None, max_length=128)


class TokenRead(BaseModel):
    """A new token: shown once, stored only hashed."""

    token: str
    role: str
    room_ids: list[str]
    token_id: int | None = None


class TokenInfoRead(BaseModel):
    """A stored token (never the token itself)."""

    token_id: int
    label: str | None
    role: str
    room_ids: list[str]
    created_at: dt.datetime
    revoked_at: dt.datetime | None


class Prediction(BaseModel):
    """kNN mean and deviation for one machine in a room."""

    machine_id: int
    mean: float
    sd: float


class ErrorBody(BaseModel):
    """Every error."""

    detail: str
    code: str
