"""The parameters of a build, stored with it, and the numbers of its phases in its seeds."""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from simulator import SimSettings


class BuildParams(BaseModel):
    """Everything that decides a build's content; the defaults are the paper's scale."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    train_rooms: int = Field(1000, ge=1, description="training rooms (columns of R)")
    library_rooms: int = Field(200, ge=1, description="training rooms that each give a machine")
    candidates: int = Field(700, ge=1, description="random machines tried on each library room")
    test_rooms: int = Field(526, ge=0, description="held-out test rooms")
    bank_runs: int = Field(10, ge=0, description="runs of every library machine on each test room")
    rating_runs: int = Field(1, ge=1, description="runs averaged into one rating")
    seed: int = Field(0, ge=0, description="seed of the whole build")
    rooms_dir: str | None = Field(None, description="folder whose maps are the test rooms")
    homes_share: float = Field(
        0.0, ge=0, le=1, allow_inf_nan=False,
        description="share of the generated training and test rooms that are whole homes",
    )  # fmt: skip
    sim: SimSettings = Field(default_factory=SimSettings)

    @model_validator(mode="after")
    def _library_within_train(self) -> BuildParams:
        if self.library_rooms > self.train_rooms:
            raise ValueError(
                f"library_rooms: {self.library_rooms} library rooms need at least as many "
                f"training rooms (train_rooms is {self.train_rooms})"
            )
        return self

    def canonical(self) -> str:
        """Canonical JSON of the parameters (what is stored and compared). A field added after
        builds were stored is left out at its default (``ADDED_FIELDS``), so that those builds
        keep their digest and can still be resumed."""
        doc = self.model_dump(mode="json")
        for name, default in ADDED_FIELDS.items():
            if doc[name] == default:
                del doc[name]
        return json.dumps(doc, sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """SHA-256 of the canonical JSON."""
        return hashlib.sha256(self.canonical().encode()).hexdigest()

    def differences(self, other: BuildParams) -> dict[str, tuple[Any, Any]]:
        """Fields that differ from ``other``: name -> (ours, theirs)."""
        a, b = self.model_dump(mode="json"), other.model_dump(mode="json")
        return {k: (a[k], b[k]) for k in a if a[k] != b[k]}


ADDED_FIELDS: dict[str, Any] = {"homes_share": 0.0}
"""Fields added to the parameters after builds were stored, with the default they had then."""


def is_home(index: int, share: float) -> bool:
    """Whether generated room ``index`` of a split is a home: spread evenly, ``share`` of each
    run of rooms (room i is a home when floor((i + 1) share) passes floor(i share))."""
    return math.floor((index + 1) * share + 1e-9) > math.floor(index * share + 1e-9)


PHASES = {"room": 1, "candidate": 2, "library": 3, "matrix": 4, "bank": 5, "noise": 6}
"""The number of each phase: the key after the build seed in the seeds of its runs (the rule is
``formats.seeds``'s). Fixed for good, as every stored build depends on them; ``room`` is taken
but unused (the rooms come from ``tasks.room_generator_seed``)."""
