"""The server's own request and response bodies (pydantic), apart from the tables.

The bodies robots and the server share (``RecommendRequest``, ``ReportCreate``, ``TrialRead``,
``RoomRead``, ``ErrorBody`` ...) are ``formats.wire``'s and are re-exported here; what is the
server's alone is defined here: the strategies' parameters and the room forms built from the
strategy registry, uploads, tokens' listings, predictions. Every request model is strict, as
``formats.wire.RequestBody`` is.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import fields
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    Discriminator,
    Field,
    Tag,
    create_model,
    field_validator,
)

from formats import RequestBody as _In
from formats import (
    RoomId,
    RoomMap,
    RoomMetaBase,
)
from recommend import STRATEGIES


def _utc(v: Any) -> Any:
    """A time without its zone (SQLite keeps none) is UTC: RFC 3339 wants the offset."""
    return v.replace(tzinfo=dt.UTC) if isinstance(v, dt.datetime) and v.tzinfo is None else v


UtcDatetime = Annotated[dt.datetime, AfterValidator(_utc)]
"""A time in a response, always with its offset."""


class MachineCreate(_In):
    """An operator uploads a state machine (SPEC's ``fleetrec.machine/1`` document)."""

    name: RoomId
    machine: dict[str, Any] = Field(
        description="the machine document (``fleetrec.machine/1``), validated before storing"
    )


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


# -- strategies and their parameters ---------------------------------------------------------------

PARAM_FIELDS: dict[str, Any] = {
    "c": Field(None, ge=0.0, description="exploration scale c of the bonus"),
    "noise_floor": Field(None, gt=0.0, description="floor under the variance of one run"),
    "rating_noise_var": Field(None, ge=0.0, description="variance of one rating in R"),
    "bandwidth": Field(None, ge=0.0, description="the kernel's share of Sigma"),
    "weight": Field(None, ge=0.0, le=1.0, description="the Gaussian posterior's share"),
    "map_weight": Field(None, ge=0.0, le=1.0, description="the map prior's share of precision"),
    "map_gate": Field(None, gt=0.0, description="the residual level that turns the prior off"),
    "map_k": Field(None, ge=1.0, description="rooms nearest in feature space"),
    "map_trust": Field(None, gt=0.0, description="pseudo-machines on which the prior agrees"),
    "map_evidence": Field(None, ge=0.0, description="nats the database mean may win by"),
}
"""The constraints of every strategy parameter, by name (the strategies' ``check`` methods)."""


def _camel(name: str) -> str:
    return "".join(p.capitalize() for p in name.replace("-", "_").split("_"))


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


class EmptyMeta(RoomMetaBase):
    """A room's meta without a strategy of its own: no strategy parameters either."""

    strategy_params: None = Field(None, description="only with a `strategy`")

    @field_validator("strategy_params", mode="before")
    @classmethod
    def _needs_a_strategy(cls, value: Any) -> None:
        if value is not None:
            raise ValueError("needs a strategy: give the room's strategy too")
        return value


class DefaultRoomCreate(_In):
    """A new fleet room on the server's default strategy."""

    room_id: RoomId
    strategy: None = None
    meta: EmptyMeta = Field(default_factory=EmptyMeta)
    map: RoomMap | None = None


_MAP: dict[str, Any] = {"map": (RoomMap | None, Field(None, description="the room's map"))}


UNION_TAGS = frozenset({"default", *STRATEGIES})
"""The tags of the bodies' variants (a strategy's name, or the default), which pydantic puts in an
error's location; the error messages leave them out."""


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
        map: RoomMap | None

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
                *_variants("RoomCreate", {"room_id": (RoomId, ...), **_MAP}, "meta"),
            )
        ],
        Discriminator(
            _room_tag, custom_error_type="invalid_strategy",
            custom_error_message=f"strategy: one of {', '.join(sorted(STRATEGIES))} (or none)",
        ),
    ]  # fmt: skip
    """``POST /rooms``: a room id, optionally a strategy with ``meta.strategy_params``, and
    optionally the room's ``map`` (its features are stored)."""
