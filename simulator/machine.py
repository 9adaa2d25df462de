"""State machines: the JSON format of SPEC, its validation, and the arrays the kernel runs.

A machine has states (each with one instruction), timers, and a transition table
T(state, event) -> set of states. Events are ``collision``, ``bump0`` ... ``bumpN-1`` (the robot's
bump sensors in order) and the names of the machine's timers.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

MACHINE_FORMAT = "fleetrec.machine/1"
SCHEMA_PATH = Path(__file__).with_name("machine.schema.json")
NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_.\-]{0,63}$"
BUMP_RE = re.compile(r"^bump(0|[1-9][0-9]*)$")
MAX_STATES = 64
MAX_TIMERS = 16
MAX_TRANSITIONS = 1024
"""Sizes of a machine (a state's transitions name at most MAX_STATES targets)."""

DRIVE, SPIRAL = 0, 1
"""Instruction kinds as the kernel knows them."""


class MachineError(ValueError):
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

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, populate_by_name=True)


class Machine(_Strict):
    """A state machine in the ``fleetrec.machine/1`` format."""

    format: Literal["fleetrec.machine/1"] = "fleetrec.machine/1"
    states: list[State] = Field(min_length=1, max_length=MAX_STATES)
    initial: str = Field(pattern=NAME_PATTERN)
    timers: list[Timer] = Field(default_factory=list, max_length=MAX_TIMERS)
    transitions: list[Transition] = Field(default_factory=list, max_length=MAX_TRANSITIONS)

    @model_validator(mode="after")
    def _references(self) -> Machine:
        names = [s.name for s in self.states]
        for i, n in enumerate(names):
            if names.index(n) != i:
                raise ValueError(f"states[{i}].name: duplicate state name {n!r}")
        if self.initial not in names:
            raise ValueError(f"initial: unknown state {self.initial!r}")
        timer_names = [t.name for t in self.timers]
        for i, t in enumerate(timer_names):
            if timer_names.index(t) != i:
                raise ValueError(f"timers[{i}].name: duplicate timer name {t!r}")
            if t == "collision" or BUMP_RE.match(t):
                raise ValueError(f"timers[{i}].name: {t!r} is a sensor event name")
        for i, tr in enumerate(self.transitions):
            if tr.from_ not in names:
                raise ValueError(f"transitions[{i}].from: unknown state {tr.from_!r}")
            if tr.on != "collision" and not BUMP_RE.match(tr.on) and tr.on not in timer_names:
                raise ValueError(
                    f"transitions[{i}].on: unknown event {tr.on!r} "
                    "(collision, bump<N> or a timer of this machine)"
                )
            for j, target in enumerate(tr.to):
                if target not in names:
                    raise ValueError(f"transitions[{i}].to[{j}]: unknown state {target!r}")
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
            raise MachineError(f"{source}: {_describe(exc)}") from None

    @classmethod
    def from_json(cls, text: str | bytes, *, source: str = "machine") -> Machine:
        """Parse and validate JSON text."""
        try:
            doc = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise MachineError(f"{source}: not valid JSON ({exc})") from None
        return cls.from_dict(doc, source=source)

    @classmethod
    def load(cls, path: str | Path) -> Machine:
        """Read and validate a machine file."""
        p = Path(path)
        try:
            text = p.read_bytes()
        except OSError as exc:
            raise MachineError(f"{p}: cannot read machine file ({exc.strerror})") from None
        return cls.from_json(text, source=str(p))

    def save(self, path: str | Path) -> Path:
        """Write the machine as JSON."""
        p = Path(path)
        p.write_text(self.to_json() + "\n")
        return p

    def event_names(self, n_bumps: int) -> list[str]:
        """Event names in kernel order: collision, bump0..bumpN-1, then the timers."""
        return ["collision", *(f"bump{i}" for i in range(n_bumps)), *(t.name for t in self.timers)]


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


def _describe(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors()[:5]:
        where = _loc(tuple(err["loc"]))
        msg = err["msg"].removeprefix("Value error, ")
        parts.append(f"{where}: {msg}" if where else msg)
    return "; ".join(parts)


def json_schema() -> dict[str, Any]:
    """The JSON Schema of the machine format (the shipped ``machine.schema.json``)."""
    schema = Machine.model_json_schema(by_alias=True)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://fleetrec.dev/schemas/fleetrec.machine-1.json"
    return schema


@dataclass(frozen=True)
class CompiledMachine:
    """A machine as contiguous arrays for the kernel; transitions in CSR form by (state, event)."""

    kinds: npt.NDArray[np.int64]
    p1: npt.NDArray[np.float64]
    """drive: v fraction; spiral: v0."""
    p2: npt.NDArray[np.float64]
    """drive: w fraction; spiral: unused (0)."""
    timer_ticks: npt.NDArray[np.int64]
    trans_ptr: npt.NDArray[np.int64]
    """Targets of (s, e) are ``trans_to[trans_ptr[s*n_events+e]:trans_ptr[s*n_events+e+1]]``."""
    trans_to: npt.NDArray[np.int64]
    n_events: int
    initial: int
    event_names: tuple[str, ...]
    state_names: tuple[str, ...]


def compile_machine(machine: Machine, n_bumps: int, tick_s: float) -> CompiledMachine:
    """Arrays for the kernel; refuses bump events the robot (``n_bumps`` sensors) does not have."""
    names = [s.name for s in machine.states]
    index = {n: i for i, n in enumerate(names)}
    events = machine.event_names(n_bumps)
    ev_index = {e: i for i, e in enumerate(events)}
    n_s, n_e = len(names), len(events)
    kinds = np.zeros(n_s, np.int64)
    p1 = np.zeros(n_s, np.float64)
    p2 = np.zeros(n_s, np.float64)
    for i, st in enumerate(machine.states):
        ins = st.instruction
        if isinstance(ins, Drive):
            kinds[i], p1[i], p2[i] = DRIVE, ins.v, ins.w
        else:
            kinds[i], p1[i] = SPIRAL, ins.v0
    targets: list[list[set[int]]] = [[set() for _ in range(n_e)] for _ in range(n_s)]
    for i, tr in enumerate(machine.transitions):
        if tr.on not in ev_index:
            raise MachineError(
                f"transitions[{i}].on: {tr.on!r} but the robot has {n_bumps} bump sensors "
                f"(bump0..bump{n_bumps - 1})"
            )
        targets[index[tr.from_]][ev_index[tr.on]].update(index[t] for t in tr.to)
    ptr = [0]
    to: list[int] = []
    for s in range(n_s):
        for e in range(n_e):
            to.extend(sorted(targets[s][e]))
            ptr.append(len(to))
    # A timer of d seconds fires from the first tick at which d seconds have passed in the state.
    timer_ticks = np.array(
        [max(1, int(np.ceil(t.seconds / tick_s - 1e-9))) for t in machine.timers], np.int64
    )
    return CompiledMachine(
        kinds=kinds,
        p1=p1,
        p2=p2,
        timer_ticks=timer_ticks,
        trans_ptr=np.array(ptr, np.int64),
        trans_to=np.array(to, np.int64),
        n_events=n_e,
        initial=index[machine.initial],
        event_names=tuple(events),
        state_names=tuple(names),
    )
