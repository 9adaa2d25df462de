"""Request and response bodies of the API (pydantic), apart from the tables.

Every request model is strict: numbers must be JSON numbers (a string or a boolean is refused),
and every string refuses control characters (NUL included) before anything reaches SQL. Room ids
are one type, ``RoomId``, wherever they appear (body, path or query).
"""

from __future__ import annotations

import datetime as dt
from dataclasses import fields
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    StringConstraints,
    Tag,
    create_model,
    model_validator,
)

from server.recommend.strategies import STRATEGIES

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.:\-]{0,127}$"
NO_CONTROL = r"^[^\x00-\x1f\x7f-\x9f]*$"
"""No control character (C0, DEL, C1) anywhere in the string."""
MAX_ID = 2**31 - 1
"""Ids are SQL integers: larger numbers name nothing."""

RoomId = Annotated[
    str, StringConstraints(pattern=ID_PATTERN, max_length=128), Field(examples=["kitchen-1"])
]
"""A room's id: 1 to 128 of letters, digits and ``_.:-``, starting with a letter or a digit."""
Key = Annotated[str, StringConstraints(pattern=NO_CONTROL, min_length=1, max_length=64)]
"""A decision or report id: 1 to 64 characters, no control character."""
Label = Annotated[str, StringConstraints(pattern=NO_CONTROL, max_length=128)]
Coverage = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


def _integral(v: Any) -> Any:
    """A JSON number with no fraction (``3.0``) is an integer, as JSON Schema says."""
    return int(v) if isinstance(v, float) and v.is_integer() else v


def _utc(v: Any) -> Any:
    """A time without its zone (SQLite keeps none) is UTC: RFC 3339 wants the offset."""
    return v.replace(tzinfo=dt.UTC) if isinstance(v, dt.datetime) and v.tzinfo is None else v


UtcDatetime = Annotated[dt.datetime, AfterValidator(_utc)]
"""A time in a response, always with its offset."""

DbId = Annotated[int, Field(ge=1, le=MAX_ID), BeforeValidator(_integral)]
Split = Literal["train", "test", "fleet"]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class RecommendRequest(_In):
    """A robot asks which machine to run next in its room."""

    room_id: RoomId


class RecommendResponse(BaseModel):
    """The stored decision."""

    decision_id: str
    room_id: str
    machine_id: int
    trial: int
    strategy: str
    predicted_coverage: float | None
    score: float | None


def _report_forms(schema: dict[str, Any]) -> None:
    """The two forms of a report, as the schema (a null field is an absent one)."""
    null = {"type": "null"}
    given = {}  # each optional field's schema without its null
    for name, prop in schema["properties"].items():
        options = [o for o in prop.get("anyOf", [prop]) if o.get("type") != "null"]
        given[name] = options[0]
    own = ("room_id", "machine_id", "report_id")
    schema["oneOf"] = [
        {"required": ["decision_id"],
         "properties": {"decision_id": given["decision_id"], **dict.fromkeys(own, null)}},
        {"required": list(own),
         "properties": {"decision_id": null, **{k: given[k] for k in own}}},
    ]  # fmt: skip


class ReportCreate(_In):
    """A run's coverage: for a decision, or for a machine the robot chose (with its report id)."""

    model_config = ConfigDict(json_schema_extra=_report_forms)

    coverage: Coverage
    decision_id: Key | None = None
    room_id: RoomId | None = None
    machine_id: DbId | None = None
    report_id: Key | None = None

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


class MachineRead(BaseModel):
    """A machine's summary (the document itself is ``GET /machines/{id}``)."""

    machine_id: int
    name: str
    in_library: bool
    sha256: str


class MachineCreate(_In):
    """An operator uploads a state machine (SPEC's ``fleetrec.machine/1`` document)."""

    name: RoomId
    machine: dict[str, Any] = Field(
        description="the machine document (``fleetrec.machine/1``), validated before storing"
    )


class RobotTokenCreate(_In):
    """An operator creates a robot's token, bound to rooms (unknown rooms are registered)."""

    role: Literal["robot"]
    room_ids: list[RoomId] = Field(min_length=1, max_length=1000)
    label: Label | None = None


class OperatorTokenCreate(_In):
    """An operator creates another operator's token."""

    role: Literal["operator"]
    room_ids: list[RoomId] = Field(default_factory=list, max_length=0)
    label: Label | None = None


TokenCreate = Annotated[RobotTokenCreate | OperatorTokenCreate, Field(discriminator="role")]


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
    created_at: UtcDatetime
    revoked_at: UtcDatetime | None


class Prediction(BaseModel):
    """kNN mean and deviation for one machine in a room."""

    machine_id: int
    mean: float
    sd: float


class ErrorBody(BaseModel):
    """Every error."""

    detail: str
    code: str


# -- strategies and their parameters ---------------------------------------------------------------

PARAM_FIELDS: dict[str, Any] = {
    "c": Field(None, ge=0.0, description="exploration scale c of the bonus"),
    "noise_floor": Field(None, gt=0.0, description="floor under the variance of one run"),
    "rating_noise_var": Field(None, ge=0.0, description="variance of one rating in R"),
    "bandwidth": Field(None, ge=0.0, description="the kernel's share of Sigma"),
    "weight": Field(None, ge=0.0, le=1.0, description="the Gaussian posterior's share"),
}
"""The constraints of every strategy parameter, by name (the strategies' ``check`` methods)."""


def _camel(name: str) -> str:
    return "".join(p.capitalize() for p in name.split("_"))


def _params_model(name: str) -> type[BaseModel]:
    own = [f.name for f in fields(STRATEGIES[name].params_type)]
    spec: dict[str, Any] = {
        n: (Annotated[float | None, Field(allow_inf_nan=False)], PARAM_FIELDS[n]) for n in own
    }
    return create_model(f"{_camel(name)}Params", __base__=_In, **spec)


PARAMS: dict[str, type[BaseModel]] = {name: _params_model(name) for name in STRATEGIES}
"""The parameters a strategy takes, as request models (unset fields keep their defaults)."""


def params_of(model: BaseModel) -> dict[str, float]:
    """The parameters that were given."""
    return {k: float(v) for k, v in model.model_dump(exclude_none=True).items()}


def _variants(kind: str, extra: dict[str, Any], params_at: str) -> list[Any]:
    out = []
    for name in STRATEGIES:
        spec: dict[str, Any] = {"params": (PARAMS[name], Field(default_factory=PARAMS[name]))}
        if params_at == "meta":
            meta: type[BaseModel] = create_model(
                f"{_camel(name)}RoomMeta", __base__=RoomMetaBase, strategy_params=spec["params"]
            )
            spec = {"meta": (meta, Field(default_factory=meta))}
        fields_: dict[str, Any] = {**extra, "strategy": (Literal[name], ...), **spec}
        model: type[BaseModel] = create_model(f"{_camel(name)}{kind}", __base__=_In, **fields_)
        out.append(Annotated[model, Tag(name)])
    return out


RoomRef = Annotated[str, StringConstraints(pattern=NO_CONTROL, min_length=1, max_length=1024)]


class RoomMetaBase(_In):
    """What a robot may say of its room: where its map comes from (``ref``) and its scale."""

    ref: RoomRef | None = None
    resolution_m: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] | None = None


class EmptyMeta(RoomMetaBase):
    """A room's meta without a strategy of its own: no strategy parameters either."""


class DefaultRoomCreate(_In):
    """A new fleet room on the server's default strategy."""

    room_id: RoomId
    strategy: None = None
    meta: EmptyMeta = Field(default_factory=EmptyMeta)


def _room_tag(v: Any) -> str | None:
    if isinstance(v, dict):
        s = v.get("strategy")
        return "default" if s is None else s if isinstance(s, str) else None
    return getattr(v, "strategy", None) or "default"


if TYPE_CHECKING:  # what the routes see of the unions below

    class StrategyUpdate(_In):
        """``PUT /rooms/{id}/strategy``."""

        strategy: str
        params: BaseModel

    class _Meta(RoomMetaBase):
        strategy_params: BaseModel

    class RoomCreate(_In):
        """``POST /rooms``."""

        room_id: str
        strategy: str | None
        meta: _Meta

else:
    StrategyUpdate = Annotated[
        Union[tuple(_variants("StrategyUpdate", {}, "params"))],  # noqa: UP007
        Field(discriminator="strategy"),
    ]
    """``PUT /rooms/{id}/strategy``: ``{"strategy": NAME, "params": {...}}``, NAME's params."""

    RoomCreate = Annotated[
        Union[
            (
                Annotated[DefaultRoomCreate, Tag("default")],
                *_variants("RoomCreate", {"room_id": (RoomId, ...)}, "meta"),
            )
        ],
        Discriminator(_room_tag),
    ]
    """``POST /rooms``: a room id, and optionally a strategy with ``meta.strategy_params``."""
