"""Rooms: look-up, creation, a room's trials and measured means, its strategy."""

from __future__ import annotations

import base64
import binascii
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sqlalchemy import Connection, bindparam, insert, select, update
from sqlalchemy.exc import IntegrityError

from formats import (
    MapError,
    MapTooLargeError,
    RoomMap,
    features_json,
    image_features,
    is_room_id,
)
from recommend import STRATEGIES, RecommenderConfig, make_params, strategy_class
from server.db import Room, RoomMachineStats, Trial
from server.errors import ConflictError, InvalidError, NotFoundError, TooLargeError

if TYPE_CHECKING:
    from server.services.principals import Principal


@dataclass(frozen=True)
class RoomRow:
    """What the service needs of a room."""

    id: int
    name: str
    split: str
    origin: str
    strategy: str | None
    params: dict[str, float]


def room_row(r: Any) -> RoomRow:
    """A ``RoomRow`` from a result row with the room's columns.

    A stored strategy or parameters that are not valid (written before they were validated, or
    by hand) are ignored: the room runs on the default strategy rather than failing.
    """
    strategy = r.strategy if r.strategy in STRATEGIES else None
    return RoomRow(int(r.id), str(r.name), str(r.split), str(r.origin), strategy,
                   _stored_params(strategy, r.meta))  # fmt: skip


def _stored_params(strategy: str | None, meta_text: str | None) -> dict[str, float]:
    try:
        params = json.loads(meta_text or "{}").get("strategy_params", {})
        if strategy is None or not params:
            return {}
        check_strategy(strategy, params)
    except (ValueError, AttributeError, InvalidError):
        return {}
    return {str(k): float(v) for k, v in params.items()}


def check_strategy(strategy: str, params: dict[str, Any]) -> None:
    """Refuse (422) an unknown strategy, or parameters it does not take or that are out of range."""
    try:
        strategy_class(strategy)
        if not isinstance(params, dict) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in params.values()
        ):
            raise ValueError(f"bad parameters for {strategy!r}: numbers by name")
        make_params(strategy, params)
    except ValueError as exc:
        raise InvalidError(str(exc)) from None


_COLUMNS = (Room.id, Room.name, Room.split, Room.origin, Room.strategy, Room.meta)
_BY_NAME = select(*_COLUMNS).where(Room.name == bindparam("name"))


def get_room(*, conn: Connection, name: str) -> RoomRow:
    """The room called ``name``, or 404 (without a query, for a name no room can have)."""
    r = conn.execute(_BY_NAME, {"name": name}).first() if is_room_id(name) else None
    if r is None:
        raise NotFoundError(f"no room {name!r}")
    return room_row(r)


def visible_room(*, conn: Connection, name: str, principal: Principal) -> RoomRow:
    """The room called ``name`` if the caller may use it.

    An operator gets 404 for a room that does not exist; a robot gets the same 403 for a room
    that is not its own and for one that does not exist, so it learns nothing of other rooms.
    """
    try:
        room = get_room(conn=conn, name=name)
    except NotFoundError:
        principal.require_operator_or_room(None)
        raise
    principal.require_room(room.id)
    return room


def room_map_features(room_map: RoomMap, *, max_bytes: int, max_pixels: int) -> str:
    """The stored form of a registered map's features; 413 or 422 naming what is wrong with it.

    Computed before anything is written, so a bad map registers nothing.
    """
    if len(room_map.image) > 4 * (max_bytes + 2) // 3 + 4:
        raise TooLargeError(f"map: the image is larger than {max_bytes} bytes")
    try:
        data = base64.b64decode(room_map.image, validate=True)
    except (binascii.Error, ValueError):
        raise InvalidError("map: the image is not base64 (RFC 4648, no line breaks)") from None
    if len(data) > max_bytes:
        raise TooLargeError(f"map: the image is larger than {max_bytes} bytes")
    try:
        return features_json(image_features(data, room_map.resolution_m, max_pixels))
    except MapTooLargeError as exc:
        raise TooLargeError(f"map: {exc}") from None
    except MapError as exc:
        raise InvalidError(f"map: {exc}") from None


def create_room(
    *, conn: Connection, name: str, strategy: str | None = None,
    meta: dict[str, Any] | None = None, features: str | None = None,
) -> RoomRow:  # fmt: skip
    """A new fleet room (with its map's features); 422 for a bad strategy or parameters, 409 if
    the name is taken."""
    params = (meta or {}).get("strategy_params", {})
    if strategy is not None:
        check_strategy(strategy, params)
    elif params:
        raise InvalidError("meta.strategy_params need a strategy")
    try:
        with conn.begin_nested():
            conn.execute(
                insert(Room).values(
                    name=name, split="fleet", origin="fleet", rows=0, cols=0, cell_m=0.0254,
                    meta=json.dumps(meta or {}), strategy=strategy, features=features,
                )
            )  # fmt: skip
    except IntegrityError:
        if conn.execute(select(Room.id).where(Room.name == name)).first() is None:
            raise
        raise ConflictError(f"room {name!r} exists") from None
    return get_room(conn=conn, name=name)


def ensure_room(*, conn: Connection, name: str) -> int:
    """The id of room ``name``, registering it as a fleet room if it is new."""
    found = conn.execute(select(Room.id).where(Room.name == name)).scalar_one_or_none()
    if found is not None:
        return int(found)
    return create_room(conn=conn, name=name).id


def set_strategy(
    *, conn: Connection, room: RoomRow, strategy: str, params: dict[str, float],
    config: RecommenderConfig,
) -> None:  # fmt: skip
    """Set a room's strategy and its own parameters (validated on the configuration's)."""
    check_strategy(strategy, params)
    try:
        config.check_overrides(strategy, params)
    except ValueError as exc:
        raise InvalidError(str(exc)) from None
    meta = json.loads(
        conn.execute(select(Room.meta).where(Room.id == room.id)).scalar_one() or "{}"
    )
    meta["strategy_params"] = params
    conn.execute(
        update(Room).where(Room.id == room.id).values(strategy=strategy, meta=json.dumps(meta))
    )


def room_trials(
    *, conn: Connection, room_id: int
) -> list[tuple[int, int, float, str | None, str | None]]:
    """The room's trials in order: (trial id, machine id, coverage, decision id, report id)."""
    q = (
        select(Trial.id, Trial.machine_id, Trial.coverage, Trial.decision_id, Trial.report_id)
        .where(Trial.room_id == room_id)
        .order_by(Trial.id)
    )
    return [(int(a), int(b), float(c), d, e) for a, b, c, d, e in conn.execute(q)]


def measured(*, conn: Connection, room_id: int) -> list[tuple[int, int, float]]:
    """Per machine measured in the room: (machine id, count, mean), from the kept aggregates."""
    s = RoomMachineStats
    q = select(s.machine_id, s.n, s.total).where(s.room_id == room_id).order_by(s.machine_id)
    return [(int(m), int(n), float(total) / int(n)) for m, n, total in conn.execute(q)]
