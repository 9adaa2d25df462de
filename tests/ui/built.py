"""The console's test helpers: a tiny real build, trials written as the server writes them, and
the statements an app runs."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import Engine, event, func, insert, select

from fleetrec.build.params import BuildParams
from fleetrec.build.tasks import room_generator_seed
from server.db.models import Decision, Room, Trial
from server.services.rooms import create_room
from simulator.settings import SimSettings

TINY = BuildParams(
    train_rooms=4, library_rooms=2, candidates=3, test_rooms=2, bank_runs=2, seed=5,
    sim=SimSettings(duration_s=20.0),
)  # fmt: skip
TEST_MAP = f"generated:{room_generator_seed(TINY.seed, 'test')}:{{}}"
"""The map of test room j of the tiny build (``TEST_MAP.format(j)``)."""


def add_trials(
    engine: Engine, room: str, runs: list[tuple[int, float]], strategy: str = "neo"
) -> None:
    """Decided and reported trials, as the server stores them: (machine, coverage) in order."""
    with engine.begin() as conn:
        room_id = conn.execute(select(Room.id).where(Room.name == room)).scalar_one()
        first = conn.execute(
            select(func.coalesce(func.max(Decision.trial), 0)).where(Decision.room_id == room_id)
        ).scalar_one()
        for k, (machine, coverage) in enumerate(runs, start=first + 1):
            did = str(uuid.uuid4())
            conn.execute(insert(Decision).values(id=did, room_id=room_id, machine_id=machine,
                                                 trial=k, strategy=strategy))  # fmt: skip
            conn.execute(insert(Trial).values(room_id=room_id, machine_id=machine,
                                              decision_id=did, coverage=coverage))  # fmt: skip


def fleet_room(engine: Engine, name: str, ref: str | None) -> None:
    """A fleet room, with the map reference its robot sent (or none)."""
    with engine.begin() as conn:
        create_room(conn=conn, name=name, meta={"ref": ref} if ref else {})


@contextmanager
def statements(*engines: Engine) -> Iterator[list[str]]:
    """The SQL statements the ``engines`` run inside the block (each engine counted once)."""
    seen: list[str] = []
    unique = list({id(e): e for e in engines}.values())

    def count(*args: object) -> None:
        sql = str(args[2])
        if sql.strip().upper() not in ("BEGIN", "BEGIN IMMEDIATE", "COMMIT", "ROLLBACK"):
            seen.append(sql)

    for engine in unique:
        event.listen(engine, "before_cursor_execute", count)
    try:
        yield seen
    finally:
        for engine in unique:
            event.remove(engine, "before_cursor_execute", count)


def app_engines(c: Any) -> tuple[Engine, Engine]:
    """The reader (where the console and the JSON API read) and the writer of a ``Console``."""
    state = c.client.app.state.fleetrec
    return state.reader, state.engine
