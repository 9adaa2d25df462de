"""``POST /recommend``: the room's strategy chooses from its whole history; stored, then returned.

Concurrency: a decision takes the next trial number of its room under the unique constraint
(room, trial); two robots of one room deciding at once collide there and the later one decides
again on the history as it now stands, so every decision is made from a consistent history.
"""

from __future__ import annotations

import uuid

import numpy as np
from sqlalchemy import Connection, Engine, bindparam, func, insert, select
from sqlalchemy.exc import IntegrityError

from server.db.models import Decision, Trial
from server.errors import ConflictError, InvalidError
from server.library import Library
from server.recommend.state import RoomHistory
from server.recommend.strategies import STRATEGIES
from server.schemas import RecommendResponse
from server.services.rooms import RoomRow, get_room
from server.settings import Settings

RETRIES = 20


def room_history(*, conn: Connection, room_id: int, library: Library) -> RoomHistory:
    """The room's trials of library machines as a ``RoomHistory`` (summed in SQL)."""
    rows = conn.execute(_SUMS, {"room_id": room_id})
    return RoomHistory.from_sums(
        len(library.machine_ids),
        ((library.column[m], n, s, ss) for m, n, s, ss in rows if m in library.column),
    )


_SUMS = (
    select(Trial.machine_id, func.count(), func.sum(Trial.coverage),
           func.sum(Trial.coverage * Trial.coverage))
    .where(Trial.room_id == bindparam("room_id"))
    .group_by(Trial.machine_id)
)  # fmt: skip
"""Per machine of a room: count, sum and sum of squares of its coverages (built once)."""


def strategy_params(room: RoomRow, settings: Settings) -> tuple[str, dict[str, float]]:
    """The room's strategy and its parameters (the settings' defaults under the room's own)."""
    name = room.strategy or settings.strategy
    defaults: dict[str, float] = {"c": settings.exploration_c, "noise_floor": settings.noise_floor}
    fields = getattr(STRATEGIES[name].params_type, "__dataclass_fields__", {})
    params = {k: v for k, v in defaults.items() if k in fields}
    params.update(room.params)
    return name, params


def recommend(
    *, engine: Engine, library: Library, settings: Settings, room_name: str,
    rng: np.random.Generator,
) -> RecommendResponse:  # fmt: skip
    """Choose, store and return the next decision for a room."""
    if not library.machine_ids:
        raise InvalidError("the database has no library machines: build it first (fleetrec build)")
    for _ in range(RETRIES):
        with engine.begin() as conn:
            room = get_room(conn=conn, name=room_name)
            name, params = strategy_params(room, settings)
            strategy = library.strategy(name, params)
            h = room_history(conn=conn, room_id=room.id, library=library)
            choice = strategy.choose(h, rng)
            trial = 1 + int(
                conn.execute(
                    select(func.count()).select_from(Decision).where(Decision.room_id == room.id)
                ).scalar_one()
            )
            decision_id = str(uuid.uuid4())
            machine_id = library.machine_ids[choice.arm]
            try:
                with conn.begin_nested():
                    conn.execute(
                        insert(Decision).values(
                            id=decision_id, room_id=room.id, machine_id=machine_id, trial=trial,
                            strategy=name, predicted_coverage=choice.predicted_mean,
                            score=choice.score,
                        )
                    )  # fmt: skip
            except IntegrityError:
                continue  # another robot of the room took this trial number: decide again
            return RecommendResponse(
                decision_id=decision_id, room_id=room.name, machine_id=machine_id, trial=trial,
                strategy=name, predicted_coverage=choice.predicted_mean, score=choice.score,
            )  # fmt: skip
    raise ConflictError(f"room {room_name!r} is too busy: could not take a trial number")
