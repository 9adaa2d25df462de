"""What the fleet is doing: the overview's counts, recent decisions and reports, quiet robots.

Every query is bounded: counts use the tables' primary keys, and what is recent is read from
the newest ``WINDOW`` rows by an index, whatever the size of the history.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, case, func, select

from formats import SPLITS
from server.db import Decision, Machine, Room, Trial

WINDOW = 2000
"""Rows of the newest trials and decisions that the recent figures read."""


def utc(value: Any) -> dt.datetime | None:
    """A stored time as an aware UTC datetime (SQLite gives naive UTC ones)."""
    if value is None:
        return None
    when: dt.datetime = dt.datetime.fromisoformat(value) if isinstance(value, str) else value
    return when if when.tzinfo is not None else when.replace(tzinfo=dt.UTC)


@dataclass(frozen=True)
class Recent:
    """A recent decision or report."""

    at: dt.datetime | None
    room: str
    machine_id: int
    trial: int | None
    value: float | None
    """The decision's predicted coverage, or the report's coverage."""


def counts(*, conn: Connection) -> dict[str, Any]:
    """Rooms by split, machines, library machines, trials, decisions (one statement each)."""
    splits = dict(conn.execute(select(Room.split, func.count()).group_by(Room.split)).all())
    lib = func.sum(case((Machine.in_library.is_(True), 1), else_=0))
    machines, library = conn.execute(select(func.count(), lib).select_from(Machine)).one()
    return {
        "rooms": {s: int(splits.get(s, 0)) for s in SPLITS},
        "machines": int(machines),
        "library": int(library or 0),
        "trials": int(conn.execute(select(func.count()).select_from(Trial)).scalar_one()),
        "decisions": int(conn.execute(select(func.count()).select_from(Decision)).scalar_one()),
    }


def trials_per_minute(*, conn: Connection, minutes: float = 5.0) -> float:
    """Trials stored per minute over the last ``minutes`` (from the newest trials)."""
    newest = select(Trial.created_at).order_by(Trial.id.desc()).limit(WINDOW).subquery()
    since = dt.datetime.now(dt.UTC) - dt.timedelta(minutes=minutes)
    q = select(func.count()).select_from(newest).where(newest.c.created_at >= since)
    return int(conn.execute(q).scalar_one()) / minutes


def recent_reports(*, conn: Connection, limit: int = 10) -> list[Recent]:
    """The newest trials, newest first."""
    q = (
        select(Trial.created_at, Room.name, Trial.machine_id, Decision.trial, Trial.coverage)
        .join(Room, Room.id == Trial.room_id)
        .outerjoin(Decision, Decision.id == Trial.decision_id)
        .order_by(Trial.id.desc())
        .limit(limit)
    )
    return [Recent(utc(a), str(r), int(m), t, float(c)) for a, r, m, t, c in conn.execute(q)]


_DECISION_COLUMNS = (Decision.created_at, Room.name, Decision.machine_id, Decision.trial,
                     Decision.predicted_coverage)  # fmt: skip
"""What the activity pages show of a decision."""


def recent_decisions(*, conn: Connection, limit: int = 10) -> list[Recent]:
    """The newest decisions, newest first."""
    q = (
        select(*_DECISION_COLUMNS)
        .join(Room, Room.id == Decision.room_id)
        .order_by(Decision.created_at.desc(), Decision.trial.desc())
        .limit(limit)
    )
    return [Recent(utc(a), str(r), int(m), int(t), p) for a, r, m, t, p in conn.execute(q)]


def quiet_decisions(*, conn: Connection, older_s: float, limit: int = 50) -> list[Recent]:
    """Open decisions (no report) older than ``older_s``, among the newest decisions."""
    newest = select(Decision.id).order_by(Decision.created_at.desc()).limit(WINDOW).subquery()
    cut = dt.datetime.now(dt.UTC) - dt.timedelta(seconds=older_s)
    q = (
        select(*_DECISION_COLUMNS)
        .join(newest, newest.c.id == Decision.id)
        .join(Room, Room.id == Decision.room_id)
        .outerjoin(Trial, Trial.decision_id == Decision.id)
        .where(Trial.id.is_(None), Decision.created_at < cut)
        .order_by(Decision.created_at.desc())
        .limit(limit)
    )
    return [Recent(utc(a), str(r), int(m), int(t), p) for a, r, m, t, p in conn.execute(q)]


@dataclass(frozen=True)
class RoomRate:
    """A room's share of the newest trials."""

    room: str
    trials: int
    first: dt.datetime | None
    last: dt.datetime | None

    @property
    def per_hour(self) -> float | None:
        """Trials per hour between its first and last of the window."""
        if self.first is None or self.last is None or self.trials < 2:
            return None
        span = (self.last - self.first).total_seconds()
        return None if span <= 0 else (self.trials - 1) * 3600.0 / span


def room_rates(*, conn: Connection, limit: int = 50) -> list[RoomRate]:
    """The busiest rooms among the newest trials."""
    newest = (
        select(Trial.room_id, Trial.created_at).order_by(Trial.id.desc()).limit(WINDOW).subquery()
    )
    q = (
        select(
            Room.name, func.count(), func.min(newest.c.created_at), func.max(newest.c.created_at)
        )
        .join(Room, Room.id == newest.c.room_id)
        .group_by(Room.name)
        .order_by(func.count().desc(), Room.name)
        .limit(limit)
    )
    return [RoomRate(str(r), int(n), utc(a), utc(b)) for r, n, a, b in conn.execute(q)]
