"""The HTTP API's bodies that robots and the server share: requests, responses, the error shape.

Requests are strict: numbers must be JSON numbers (a string or a boolean is refused), unknown
fields are refused, and every string refuses control characters (NUL included). Responses are
parsed ignoring fields they do not know, so a robot keeps working when the server answers more.
Room ids are one type, ``RoomId``, wherever they appear (body, path or query).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StringConstraints,
    TypeAdapter,
    ValidationError,
    model_validator,
)

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.:\-]{0,127}$"
NO_CONTROL = r"^[^\x00-\x1f\x7f-\x9f]*$"
"""No control character (C0, DEL, C1) anywhere in the string."""
MAX_ID = 2**31 - 1
"""Ids are SQL integers: larger numbers name nothing."""

RoomId = Annotated[
    str, StringConstraints(pattern=ID_PATTERN, max_length=128), Field(examples=["kitchen-1"])
]
"""A room's id: 1 to 128 of letters, digits and ``_.:-``, starting with a letter or a digit."""
_ROOM_ID: TypeAdapter[str] = TypeAdapter(RoomId)
Key = Annotated[str, StringConstraints(pattern=NO_CONTROL, min_length=1, max_length=64)]
"""A decision or report id: 1 to 64 characters, no control character."""
Label = Annotated[str, StringConstraints(pattern=NO_CONTROL, max_length=128)]
"""A token's or an uploaded result's label: at most 128 characters, no control character."""
_LABEL: TypeAdapter[str] = TypeAdapter(Label)
Coverage = Annotated[
    float, Field(ge=0.0, le=1.0, allow_inf_nan=False), AfterValidator(lambda v: v + 0.0)
]
"""A run's coverage, a fraction in [0, 1]; ``-0.0`` is ``0.0`` (stored alike on both engines)."""
RoomRef = Annotated[str, StringConstraints(pattern=NO_CONTROL, min_length=1, max_length=1024)]


def _accepts(adapter: TypeAdapter[str], value: object) -> bool:
    try:
        adapter.validate_python(value)
    except ValidationError:
        return False
    return True


def is_room_id(value: object) -> bool:
    """Whether ``value`` is a ``RoomId`` (what a path or a form may name a room by)."""
    return _accepts(_ROOM_ID, value)


def is_label(value: object) -> bool:
    """Whether ``value`` is a ``Label`` (a form's or an uploaded document's label or name)."""
    return _accepts(_LABEL, value)


def _integral(v: Any) -> Any:
    """A JSON number with no fraction (``3.0``) is an integer, as JSON Schema says."""
    return int(v) if isinstance(v, float) and v.is_integer() else v


DbId = Annotated[int, Field(ge=1, le=MAX_ID), BeforeValidator(_integral)]


class RequestBody(BaseModel):
    """A request body: strict, unknown fields refused."""

    model_config = ConfigDict(extra="forbid", strict=True)


class ResponseBody(BaseModel):
    """A response body: unknown fields are ignored, so that a newer server breaks no robot."""

    model_config = ConfigDict(extra="ignore")


# -- the robots' routes ------------------------------------------------------------------------


class RecommendRequest(RequestBody):
    """A robot asks which machine to run next in its room."""

    room_id: RoomId


class RecommendResponse(ResponseBody):
    """The stored decision; ``machine_sha256`` is the digest of the machine's document (its
    ETag), so a robot that keeps documents by digest fetches each one once."""

    decision_id: str
    room_id: str
    machine_id: int
    trial: int
    strategy: str
    predicted_coverage: float | None
    score: float | None
    machine_sha256: str | None = None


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


class ReportCreate(RequestBody):
    """A run's coverage: for a decision, or for a machine the robot chose (with its report id)."""

    model_config = ConfigDict(json_schema_extra=_report_forms)

    coverage: Coverage
    decision_id: Key | None = None
    room_id: RoomId | None = None
    machine_id: DbId | None = None
    report_id: Key | None = None
    next: bool = Field(
        False, description="also decide the room's next trial: the answer's ``next`` field"
    )

    @model_validator(mode="after")
    def _one_form(self) -> ReportCreate:
        own = (self.room_id, self.machine_id, self.report_id)
        if self.decision_id is not None:
            if any(v is not None for v in own):
                raise ValueError("give either decision_id, or room_id, machine_id and report_id")
        elif any(v is None for v in own):
            raise ValueError("a report needs decision_id, or room_id, machine_id and report_id")
        return self


class TrialRead(ResponseBody):
    """A stored trial; with ``"next": true`` in the report, the room's next decision too."""

    trial_id: int
    room_id: str
    machine_id: int
    coverage: float
    decision_id: str | None
    report_id: str | None
    next: RecommendResponse | None = None


class MachineRead(ResponseBody):
    """A machine's summary (the document itself is ``GET /machines/{id}``)."""

    machine_id: int
    name: str
    in_library: bool
    sha256: str


class ErrorBody(ResponseBody):
    """Every error."""

    detail: str
    code: str


# -- what the fleet runner uses of the operators' routes ------------------------------------------


class MachineStats(ResponseBody):
    """A machine's measured mean and count in a room."""

    machine_id: int
    count: int
    mean: float


class RoomRead(ResponseBody):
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


class RoomMetaBase(RequestBody):
    """What a robot may say of its room: where its map comes from (``ref``) and its scale."""

    ref: RoomRef | None = None
    resolution_m: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] | None = None


class RoomMap(RequestBody):
    """A room's map as its robot made it: an occupancy image (PNG or PGM, white is free floor).

    The image is standard base64 (RFC 4648) in ``image``; ``resolution_m`` is its scale in
    metres per pixel. The server refuses (422, or 413 beyond its ``FLEETREC_MAX_MAP_BYTES``) a
    map that is not an image, is empty, or has no free floor a robot fits in, and then
    registers nothing.
    """

    image: str
    resolution_m: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)]


class RobotTokenCreate(RequestBody):
    """An operator creates a robot's token, bound to rooms (unknown rooms are registered)."""

    role: Literal["robot"]
    room_ids: list[RoomId] = Field(min_length=1, max_length=1000)
    label: Label | None = None


class OperatorTokenCreate(RequestBody):
    """An operator creates another operator's token."""

    role: Literal["operator"]
    room_ids: list[RoomId] = Field(default_factory=list, max_length=0)
    label: Label | None = None


TokenCreate = Annotated[RobotTokenCreate | OperatorTokenCreate, Field(discriminator="role")]


class TokenRead(ResponseBody):
    """A new token: shown once, stored only hashed."""

    token: str
    role: str
    room_ids: list[str]
    token_id: int | None = None
