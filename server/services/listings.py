"""What the operators' JSON API lists: machines, cells of R, and the database's counts."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Connection, func, select

from formats import SPLITS
from server.db import Decision, Machine, Rating, Room, Trial

RATING_COLUMNS = ("room_id", "machine_id", "coverage", "runs", "source")
"""The columns of a listed cell of R, in order (``room_id`` is the room's name)."""


def machine_rows(
    *, conn: Connection, library: bool | None, limit: int, offset: int
) -> list[tuple[int, str, bool, str]]:
    """(id, name, in the library, sha256) of the machines in id order, the library's or all."""
    q = select(Machine.id, Machine.name, Machine.in_library, Machine.sha256).order_by(Machine.id)
    if library is not None:
        q = q.where(Machine.in_library.is_(library))
    rows = conn.execute(q.limit(limit).offset(offset)).all()
    return [(int(i), str(n), bool(b), str(h)) for i, n, b, h in rows]


def rating_rows(
    *, conn: Connection, room: str | None, machine_id: int | None, limit: int, offset: int
) -> list[tuple[Any, ...]]:
    """Cells of R (``RATING_COLUMNS``) in (room, machine) order, of one room or machine or all."""
    q = (
        select(Room.name, Rating.machine_id, Rating.coverage, Rating.runs, Rating.source)
        .join(Room, Room.id == Rating.room_id)
        .order_by(Rating.room_id, Rating.machine_id)
    )
    if room is not None:
        q = q.where(Room.name == room)
    if machine_id is not None:
        q = q.where(Rating.machine_id == machine_id)
    return [tuple(r) for r in conn.execute(q.limit(limit).offset(offset))]


def split_counts(*, conn: Connection) -> dict[str, int]:
    """How many rooms each split holds (every split of ``SPLITS``, 0 if it has none)."""
    found = dict(conn.execute(select(Room.split, func.count()).group_by(Room.split)).all())
    return {s: int(found.get(s, 0)) for s in SPLITS}


def table_counts(*, conn: Connection) -> dict[str, Any]:
    """Rooms by split, and the machines, ratings, decisions and trials stored."""

    def count(table: Any) -> int:
        return int(conn.execute(select(func.count()).select_from(table)).scalar_one())

    return {
        "rooms": split_counts(conn=conn),
        "machines": count(Machine), "ratings": count(Rating),
        "decisions": count(Decision), "trials": count(Trial),
    }  # fmt: skip
