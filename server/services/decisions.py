"""``POST /recommend``: the room's strategy chooses from its whole history; stored, then returned.

The hot path costs two round trips to the database, both outside any explicit transaction: one
statement reads the room, its last trial number and its history summed per machine (one snapshot,
so a consistent history), one inserts the decision with the next trial number. Two robots of one
room deciding at once collide on the unique constraint (room, trial); the later one reads again
and decides on the history as it now stands.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy import Connection, Engine, bindparam, func, insert, select
from sqlalchemy.exc import IntegrityError

from formats import RecommendResponse
from server.db.models import Decision, Room, RoomMachineStats
from server.errors import ConflictError, InvalidError, NotFoundError
from server.library import Library
from server.recommend import RoomHistory, decide
from server.services.rooms import RoomRow, room_row
from server.services.tokens import Principal
from server.settings import Settings

RETRIES = 20

_STATS = RoomMachineStats
_MACHINE_STATS = select(_STATS.machine_id, _STATS.n, _STATS.total, _STATS.total_sq).where(
    _STATS.room_id == bindparam("room_id")
)
"""A room's history summed per machine (kept at report time), by the room's id (built once)."""

_LAST_TRIAL = (
    select(func.coalesce(func.max(Decision.trial), 0))
    .where(Decision.room_id == Room.id)
    .scalar_subquery()
)
_STATE = (
    select(Room.id, Room.name, Room.split, Room.origin, Room.strategy, Room.meta,
           _LAST_TRIAL.label("last_trial"), _STATS.machine_id, _STATS.n,
           _STATS.total.label("s"), _STATS.total_sq.label("ss"))
    .outerjoin(_STATS, _STATS.room_id == Room.id)
    .where(Room.name == bindparam("name"))
)  # fmt: skip
"""A room, its last trial number and its history per machine, in one statement (built once)."""

_INSERT = insert(Decision).values(
    id=bindparam("id"), room_id=bindparam("room_id"), machine_id=bindparam("machine_id"),
    trial=bindparam("trial"), strategy=bindparam("strategy"),
    predicted_coverage=bindparam("predicted_coverage"), score=bindparam("score"),
)  # fmt: skip


def room_history(*, conn: Connection, room_id: int, library: Library) -> RoomHistory:
    """The room's trials of library machines as a ``RoomHistory`` (summed at report time)."""
    rows = conn.execute(_MACHINE_STATS, {"room_id": room_id})
    return _history(library, room_id, ((m, n, s, ss) for m, n, s, ss in rows))


def _history(library: Library, room_id: int, rows: Any) -> RoomHistory:
    return RoomHistory.from_sums(
        len(library.machine_ids),
        ((library.column[m], n, s, ss) for m, n, s, ss in rows if m in library.column),
        own_row=library.own_row.get(room_id, -1),
    )


def room_strategy(room: RoomRow, settings: Settings) -> tuple[str, dict[str, Any]]:
    """The room's strategy (the configuration's unless an operator set one) and its overrides."""
    return room.strategy or settings.recommender.strategy, room.params


def warm_up(library: Library, settings: Settings) -> None:
    """Run the default strategy once on an empty and on a one-trial history.

    The first call of a numba kernel in a process loads it from numba's cache (about half a
    second here); done at start-up, no robot's request waits for it.
    """
    if not library.machine_ids:
        return
    strategy = library.strategy(*room_strategy(_DEFAULT_ROOM, settings))
    h = RoomHistory(len(library.machine_ids))
    rng = np.random.default_rng(0)
    strategy.choose(h, rng)
    h.update(0, 0.5)
    strategy.choose(h, rng)


_DEFAULT_ROOM = RoomRow(0, "", "fleet", "fleet", None, {})


def _state(conn: Connection, room_name: str, library: Library) -> tuple[RoomRow, int, RoomHistory]:
    rows: Sequence[Any] = conn.execute(_STATE, {"name": room_name}).all()
    if not rows:
        raise NotFoundError(f"no room {room_name!r}")
    measured = [(r.machine_id, r.n, r.s, r.ss) for r in rows if r.machine_id is not None]
    room = room_row(rows[0])
    return room, int(rows[0].last_trial), _history(library, room.id, measured)


def recommend(
    *, engine: Engine, library: Library, settings: Settings, room_name: str,
    principal: Principal,
) -> RecommendResponse:  # fmt: skip
    """Choose, store and return the next decision for a room (403 outside a robot's rooms)."""
    if not library.machine_ids:
        raise InvalidError("the database has no library machines: build it first (fleetrec build)")
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        for _ in range(RETRIES):
            room, last, h = _state(conn, room_name, library)
            principal.require_room(room.id)
            name, overrides = room_strategy(room, settings)
            strategy = library.strategy(name, overrides)
            if strategy.needs_maps:
                h.features = library.room_features(conn, room.id)
            choice = decide(strategy, library.config, room.name, last + 1, h)
            out = RecommendResponse(
                decision_id=str(uuid.uuid4()), room_id=room.name,
                machine_id=library.machine_ids[choice.arm], trial=last + 1, strategy=name,
                predicted_coverage=choice.predicted_mean, score=choice.score,
            )  # fmt: skip
            try:
                conn.execute(_INSERT, {
                    "id": out.decision_id, "room_id": room.id, "machine_id": out.machine_id,
                    "trial": out.trial, "strategy": name,
                    "predicted_coverage": out.predicted_coverage, "score": out.score,
                })  # fmt: skip
            except IntegrityError:
                continue  # another robot of the room took this trial number: decide again
            return out
    raise ConflictError(f"room {room_name!r} is too busy: could not take a trial number")
