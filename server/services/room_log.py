"""A room's log as the console shows it: its decisions with their outcomes, its trials."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Connection, func, select

from server.db import Decision, Trial


def room_decisions(*, conn: Connection, room_id: int, limit: int = 100) -> list[Any]:
    """The room's last ``limit`` decisions, newest first, each with its trial's coverage (None
    while unreported): (trial, machine, strategy, predicted coverage, score, time, coverage)."""
    q = (
        select(Decision.trial, Decision.machine_id, Decision.strategy,
               Decision.predicted_coverage, Decision.score, Decision.created_at, Trial.coverage)
        .outerjoin(Trial, Trial.decision_id == Decision.id)
        .where(Decision.room_id == room_id)
        .order_by(Decision.trial.desc())
        .limit(limit)
    )  # fmt: skip
    return list(conn.execute(q).all())


def room_trial_rows(*, conn: Connection, room_id: int) -> list[tuple[int, int, float]]:
    """(trial id, machine, coverage) of every trial of the room, in the order stored."""
    q = select(Trial.id, Trial.machine_id, Trial.coverage).where(Trial.room_id == room_id)
    return [(int(a), int(b), float(c)) for a, b, c in conn.execute(q.order_by(Trial.id))]


def trial_count_and_last(*, conn: Connection, room_id: int) -> tuple[int, int | None]:
    """How many trials the room has, and the id of its last (None without any)."""
    n, last = conn.execute(
        select(func.count(), func.max(Trial.id)).where(Trial.room_id == room_id)
    ).one()
    return int(n), None if last is None else int(last)


def last_trial_id(*, conn: Connection) -> int:
    """The id of the newest trial of the whole fleet (0 without any)."""
    return int(conn.execute(select(func.max(Trial.id))).scalar() or 0)
