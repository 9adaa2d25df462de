"""Rooms as operators see them, a page at a time in a handful of statements.

One statement reads a page of rooms with their trial counts and last trial times, one the
page's trials summed per (room, machine); the kNN then predicts each room of the page from its
sums. ``GET /rooms`` and the console's rooms page both call ``room_summaries``.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import Connection, func, literal, select

from server.db.models import Room, Trial
from server.errors import InvalidError
from server.library import Library
from server.recommend.strategies import STRATEGIES
from server.services.decisions import history_from_sums, strategy_params
from server.services.rooms import RoomRow, room_row
from server.settings import Settings

SORTS = ("id", "name", "split", "strategy", "trials", "last_trial")


@dataclass(frozen=True)
class RoomQuery:
    """Which rooms, in which order, which page."""

    split: str | None = None
    strategy: str | None = None
    name: str | None = None
    """A substring of the room's name."""
    sort: str = "id"
    descending: bool = False
    limit: int = 50
    offset: int = 0

    def __post_init__(self) -> None:
        if self.sort not in SORTS:
            raise InvalidError(f"sort: unknown column {self.sort!r} (known: {', '.join(SORTS)})")
        if self.split is not None and self.split not in ("train", "test", "fleet"):
            raise InvalidError(f"split: unknown split {self.split!r} (train, test or fleet)")
        if self.strategy is not None and self.strategy not in STRATEGIES:
            raise InvalidError(f"strategy: unknown strategy {self.strategy!r}")


@dataclass(frozen=True)
class MachineMeasure:
    """A machine's measured count and mean in a room."""

    machine_id: int
    count: int
    mean: float


@dataclass(frozen=True)
class RoomSummary:
    """A room with its measurements and the kNN's pick."""

    room: RoomRow
    strategy: str
    trials: int
    last_trial_at: dt.datetime | None
    machines: list[MachineMeasure] = field(default_factory=list)
    best_measured: MachineMeasure | None = None
    predicted_machine_id: int | None = None
    predicted_mean: float | None = None
    predicted_regret: float | None = None


def _filtered(q: Any, query: RoomQuery, default_strategy: str) -> Any:
    if query.split is not None:
        q = q.where(Room.split == query.split)
    if query.strategy is not None:
        q = q.where(func.coalesce(Room.strategy, literal(default_strategy)) == query.strategy)
    if query.name:
        q = q.where(Room.name.contains(query.name, autoescape=True))
    return q


def count_rooms(*, conn: Connection, query: RoomQuery, settings: Settings) -> int:
    """How many rooms match the query's filters."""
    q = _filtered(select(func.count()).select_from(Room), query, settings.strategy)
    return int(conn.execute(q).scalar_one())


def _counted() -> tuple[Any, Any, Any]:
    """Rooms' columns with their trial count ``n`` and last trial time ``last``."""
    n = (
        select(func.count())
        .where(Trial.room_id == Room.id)
        .correlate(Room)
        .scalar_subquery()
        .label("n")
    )
    last = (  # the newest trial's id: from the index on trials.room_id alone
        select(func.max(Trial.id))
        .where(Trial.room_id == Room.id)
        .correlate(Room)
        .scalar_subquery()
        .label("last")
    )
    q = select(Room.id, Room.name, Room.split, Room.origin, Room.strategy, Room.meta, n, last)
    return q, n, last


def room_summaries(
    *, conn: Connection, library: Library, settings: Settings, query: RoomQuery
) -> list[RoomSummary]:
    """One page of rooms with their measurements and the kNN's best machine (two statements)."""
    q, n, last = _counted()
    order: dict[str, Any] = {
        "id": Room.id,
        "name": Room.name,
        "split": Room.split,
        "strategy": func.coalesce(Room.strategy, literal(settings.strategy)),
        "trials": n,
        "last_trial": last,
    }
    key = order[query.sort]
    q = _filtered(q, query, settings.strategy)
    q = q.order_by(key.desc() if query.descending else key.asc(), Room.id)
    rows = conn.execute(q.limit(query.limit).offset(query.offset)).all()
    return summarise(conn=conn, library=library, settings=settings, rows=rows)


def room_summary(
    *, conn: Connection, library: Library, settings: Settings, name: str
) -> RoomSummary | None:
    """One room's summary by name, or None."""
    found = conn.execute(_counted()[0].where(Room.name == name)).all()
    if not found:
        return None
    return summarise(conn=conn, library=library, settings=settings, rows=found)[0]


def summarise(
    *, conn: Connection, library: Library, settings: Settings, rows: Sequence[Any]
) -> list[RoomSummary]:
    """Summaries of room rows (with ``n`` and ``last``): their sums and last trials' times."""
    ids = [int(r.id) for r in rows]
    sums: dict[int, list[tuple[int, int, float, float]]] = {i: [] for i in ids}
    lasts = [int(r.last) for r in rows if r.last is not None]
    when: dict[int, dt.datetime] = {}
    if lasts:
        when = dict(
            conn.execute(select(Trial.id, Trial.created_at).where(Trial.id.in_(lasts))).all()
        )
    if ids:
        q = (
            select(
                Trial.room_id,
                Trial.machine_id,
                func.count(),
                func.sum(Trial.coverage),
                func.sum(Trial.coverage * Trial.coverage),
            )
            .where(Trial.room_id.in_(ids))
            .group_by(Trial.room_id, Trial.machine_id)
            .order_by(Trial.room_id, Trial.machine_id)
        )
        for room_id, m, cnt, s, ss in conn.execute(q):
            sums[int(room_id)].append((int(m), int(cnt), float(s), float(ss)))
    return [_summary(r, sums[int(r.id)], when.get(r.last), library, settings) for r in rows]


def _summary(
    r: Any,
    sums: list[tuple[int, int, float, float]],
    last: dt.datetime | None,
    library: Library,
    settings: Settings,
) -> RoomSummary:
    room = room_row(r)
    machines = [MachineMeasure(m, c, s / c) for m, c, s, _ in sums]
    best = max(machines, key=lambda x: (x.mean, -x.machine_id), default=None)
    out: dict[str, Any] = {}
    if library.machine_ids:
        pred = library.predictor.predict(history_from_sums(library, sums).means)
        j = int(np.argmax(pred.mean))
        mean = float(pred.mean[j])
        out = {"predicted_machine_id": library.machine_ids[j], "predicted_mean": mean}
        if best is not None and mean > 0:
            out["predicted_regret"] = float(max(0.0, (mean - best.mean) / mean))
    return RoomSummary(
        room=room,
        strategy=strategy_params(room, settings)[0],
        trials=int(r.n or 0),
        last_trial_at=last,
        machines=machines,
        best_measured=best,
        **out,
    )
