"""The machine document (SPEC's ``fleetrec.machine/1``): the one model, its checks and its schema.

A machine has states (each with one instruction), timers, and a transition table
T(state, event) -> set of states. Events are ``collision``, ``bump0`` ... ``bumpN-1`` (the robot's
bump sensors in order) and the names of the machine's timers. The simulator runs these documents,
the server validates uploads with the same model, and its OpenAPI serves ``json_schema()``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from formats.documents import json_problem, parse_json, read_document
from formats.errors import UserError

MACHINE_FORMAT = "fleetrec.machine/1"
NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_.\-]{0,63}$"
SENSOR_EVENT = re.compile(r"^(collision|bump(0|[1-9][0-9]*))$")
"""The events a robot's sensors raise: ``collision`` and ``bump<N>``."""
MAX_STATES = 64
MAX_TIMERS = 16
MAX_TRANSITIONS = 1024
"""Sizes of a machine (a state's transitions name at most MAX_STATES targets)."""
MAX_PROBLEMS = 5
"""How many problems a refusal names at most."""


class MachineError(UserError):
    """A state machine document that is not valid; the message names the offending field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class Drive(_Strict):
    """Drive at linear velocity ``v`` and turn rate ``w``, fractions of the maxima."""

    kind: Literal["drive"]
    v: float = Field(
        ge=-1.0, le=1.0, allow_inf_nan=False, description="linear velocity, fraction of the maximum"
    )
    w: float = Field(
        ge=-1.0, le=1.0, allow_inf_nan=False, description="turn rate, fraction of the maximum"
    )


class Spiral(_Strict):
    """Drive at the spiral speed, turning at v0 / sqrt(dt + 1) rad/s (dt: seconds in the state)."""

    kind: Literal["spiral"]
    v0: float = Field(
        ge=-12.0, le=12.0, allow_inf_nan=False, description="turn-rate scale, rad/s at state entry"
    )


Instruction = Annotated[Drive | Spiral, Field(discriminator="kind")]


class State(_Strict):
    """A named state and its instruction."""

    name: str = Field(pattern=NAME_PATTERN)
    instruction: Instruction


class Timer(_Strict):
    """A timer that fires on every tick once ``seconds`` have passed in the current state."""

    name: str = Field(pattern=NAME_PATTERN)
    seconds: float = Field(gt=0.0, le=3600.0, allow_inf_nan=False)


class Transition(_Strict):
    """On ``on`` in state ``from``, move to one of ``to`` (uniformly)."""

    from_: str = Field(alias="from", pattern=NAME_PATTERN)
    on: str = Field(pattern=NAME_PATTERN)
    to: list[Annotated[str, Field(pattern=NAME_PATTERN)]] = Field(
        min_length=1, max_length=MAX_STATES
    )


class Machine(_Strict):
    """A state machine in the ``fleetrec.machine/1`` format."""

    format: Literal["fleetrec.machine/1"] = "fleetrec.machine/1"
    states: list[State] = Field(min_length=1, max_length=MAX_STATES)
    initial: str = Field(pattern=NAME_PATTERN)
    timers: list[Timer] = Field(default_factory=list, max_length=MAX_TIMERS)
    transitions: list[Transition] = Field(default_factory=list, max_length=MAX_TRANSITIONS)

    @model_validator(mode="after")
    def _references(self) -> Machine:
        problem = _reference_problem(self)
        if problem is not None:
            raise ValueError(problem)
        return self

    # -- documents ------------------------------------------------------------------------------
    def to_json_dict(self) -> dict[str, Any]:
        """The machine as a JSON-ready dict in the SPEC format."""
        return self.model_dump(mode="json", by_alias=True)

    def to_json(self, indent: int | None = 2) -> str:
        """The machine as JSON text."""
        return json.dumps(self.to_json_dict(), indent=indent)

    @classmethod
    def from_dict(cls, doc: Any, *, source: str = "machine") -> Machine:
        """Validate a parsed document; errors name the field (``transitions[2].to[0]: ...``)."""
        try:
            return cls.model_validate(doc)
        except ValidationError as exc:
            raise MachineError(f"{source}: {'; '.join(_problems(exc))}") from None

    @classmethod
    def from_json(cls, text: str | bytes, *, source: str = "machine") -> Machine:
        """Parse and validate JSON text."""
        try:
            doc = parse_json(text)
        except json.JSONDecodeError as exc:
            raise MachineError(f"{source}: not valid JSON ({json_problem(exc)})") from None
        return cls.from_dict(doc, source=source)

    @classmethod
    def load(cls, path: str | Path) -> Machine:
        """Read and validate a machine file."""
        text, source = read_document(path, "machine", MachineError)
        return cls.from_json(text, source=source)

    def save(self, path: str | Path) -> Path:
        """Write the machine as JSON."""
        p = Path(path)
        p.write_text(self.to_json() + "\n")
        return p

    def event_names(self, n_bumps: int) -> list[str]:
        """Event names in kernel order: collision, bump0..bumpN-1, then the timers."""
        return ["collision", *(f"bump{i}" for i in range(n_bumps)), *(t.name for t in self.timers)]


def _reference_problem(m: Machine) -> str | None:
    """What a schema cannot say: names unique, and every state and event referred to exists."""
    names = [s.name for s in m.states]
    for i, n in enumerate(names):
        if names.index(n) != i:
            return f"states[{i}].name: duplicate state name {n!r}"
    if m.initial not in names:
        return f"initial: unknown state {m.initial!r}"
    timer_names = [t.name for t in m.timers]
    for i, t in enumerate(timer_names):
        if timer_names.index(t) != i:
            return f"timers[{i}].name: duplicate timer name {t!r}"
        if SENSOR_EVENT.match(t):
            return f"timers[{i}].name: {t!r} is a sensor event name"
    for i, tr in enumerate(m.transitions):
        if tr.from_ not in names:
            return f"transitions[{i}].from: unknown state {tr.from_!r}"
        if not SENSOR_EVENT.match(tr.on) and tr.on not in timer_names:
            return (
                f"transitions[{i}].on: unknown event {tr.on!r} "
                "(collision, bump<N> or a timer of this machine)"
            )
        for j, target in enumerate(tr.to):
            if target not in names:
                return f"transitions[{i}].to[{j}]: unknown state {target!r}"
    return None


def _loc(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("drive", "spiral", "function-after[_references(), Machine]"):
            continue
        else:
            out += ("." if out else "") + ("from" if part == "from_" else str(part))
    return out


def _problems(exc: ValidationError) -> list[str]:
    parts = []
    for err in exc.errors()[:MAX_PROBLEMS]:
        where = _loc(tuple(err["loc"]))
        msg = err["msg"].removeprefix("Value error, ")
        parts.append(f"{where}: {msg}" if where else msg)
    return parts


def machine_problems(doc: Any) -> list[str]:
    """What is wrong with a machine document, each naming its field; empty if it is valid."""
    try:
        Machine.model_validate(doc)
    except ValidationError as exc:
        return _problems(exc)
    return []


def json_schema() -> dict[str, Any]:
    """The JSON Schema of the machine format, generated from the model."""
    schema = Machine.model_json_schema(by_alias=True)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://fleetrec.dev/schemas/fleetrec.machine-1.json"
    return schema
