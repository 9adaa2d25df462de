"""Rooms as operators see them, a page at a time in a handful of statements.

One statement reads a page of rooms with their trial counts and last trial times, one the
page's trials summed per (room, machine); the kNN then predicts each room of the page from its
sums. ``GET /rooms`` and the console's rooms page both call ``room_summaries``.
"""

from __future__ import annotations

import datetime as dt
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import Connection, func, literal, select

from server.db.models import Room, Trial
from server.db.models import RoomMachineStats as S
from server.errors import InvalidError
from server.library import Library
from server.recommend.strategies import STRATEGIES
from server.services.decisions import room_strategy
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
    q = _filtered(select(func.count()).select_from(Room), query, settings.recommender.strategy)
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


class TrialCounts:
    """Every room's trial count and newest trial id, kept by a process and read incrementally.

    Trials are only ever added: the first call counts them all (one pass over the index on
    ``trials.room_id``), later calls only the trials past the newest ids already counted, less a
    margin of ``LAG`` ids (a transaction may commit a lower id after a higher one).
    """

    LAG = 1000

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._settled = 0
        self._base: dict[int, tuple[int, int]] = {}

    @staticmethod
    def _scan(conn: Connection, after: int, upto: int | None) -> dict[int, tuple[int, int]]:
        # rows, not GROUP BY: a range of the primary key (SQLite would group by walking the
        # whole index on room_id instead)
        q = select(Trial.room_id, Trial.id).where(Trial.id > after)
        if upto is not None:
            q = q.where(Trial.id <= upto)
        out: dict[int, tuple[int, int]] = {}
        for r, i in conn.execute(q):
            n, m = out.get(r, (0, 0))
            out[r] = (n + 1, max(m, i))
        return out

    def get(self, conn: Connection) -> dict[int, tuple[int, int]]:
        """Room id -> (trials, newest trial id), as of now."""
        with self._lock:
            newest = int(conn.execute(select(func.coalesce(func.max(Trial.id), 0))).scalar_one())
            settle = newest - self.LAG
            if settle > self._settled:
                for room, (n, m) in self._scan(conn, self._settled, settle).items():
                    old = self._base.get(room, (0, 0))
                    self._base[room] = (old[0] + n, max(old[1], m))
                self._settled = settle
            out = dict(self._base)
            for room, (n, m) in self._scan(conn, self._settled, None).items():
                old = out.get(room, (0, 0))
                out[room] = (old[0] + n, max(old[1], m))
            return out


def _sorted_by_counts(
    conn: Connection, query: RoomQuery, settings: Settings, counts: TrialCounts
) -> list[Any]:
    ids = [
        int(i)
        for i in conn.execute(
            _filtered(select(Room.id), query, settings.recommender.strategy)
        ).scalars()
    ]
    have = counts.get(conn)
    k = 0 if query.sort == "trials" else 1
    ids.sort(
        key=lambda i: (have.get(i, (0, 0))[k], -i if query.descending else i),
        reverse=query.descending,
    )
    page = ids[query.offset : query.offset + query.limit]
    if not page:
        return []
    rows = {int(r.id): r for r in conn.execute(_counted()[0].where(Room.id.in_(page)))}
    return [rows[i] for i in page]


def room_summaries(
    *,
    conn: Connection,
    library: Library,
    settings: Settings,
    query: RoomQuery,
    counts: TrialCounts | None = None,
) -> list[RoomSummary]:
    """One page of rooms with their measurements and the kNN's best machine.

    Sorted by trials or last trial, with ``counts``, the rooms are ordered by those counts.
    """
    if counts is not None and query.sort in ("trials", "last_trial"):
        rows = _sorted_by_counts(conn, query, settings, counts)
        return summarise(conn=conn, library=library, settings=settings, rows=rows)
    q, n, last = _counted()
    order: dict[str, Any] = {
        "id": Room.id,
        "name": Room.name,
        "split": Room.split,
        "strategy": func.coalesce(Room.strategy, literal(settings.recommender.strategy)),
        "trials": n,
        "last_trial": last,
    }
    key = order[query.sort]
    q = _filtered(q, query, settings.recommender.strategy)
    q = q.order_by(key.desc() if query.descending else key.asc(), Room.id)
    found = conn.execute(q.limit(query.limit).offset(query.offset)).all()
    return summarise(conn=conn, library=library, settings=settings, rows=found)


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
    """Summaries of room rows (with ``n`` and ``last``): their sums and last trials' times.

    The sums come from ``room_machine_stats`` (migration 0002), which a trigger keeps.
    """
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
            select(S.room_id, S.machine_id, S.n, S.total, S.total_sq)
            .where(S.room_id.in_(ids), S.n > 0)
            .order_by(S.room_id, S.machine_id)
        )  # the sums the trigger keeps per (room, machine): no trial is read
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
        obs = np.full(len(library.machine_ids), np.nan)
        for m, c, s, _ in sums:
            j = library.column.get(m)
            if j is not None:
                obs[j] = s / c
        pred = library.predictor.predict(obs, exclude=library.own_row.get(room.id, -1))
        j = int(np.argmax(pred.mean))
        mean = float(pred.mean[j])
        out = {"predicted_machine_id": library.machine_ids[j], "predicted_mean": mean}
        if best is not None and mean > 0:
            out["predicted_regret"] = float(max(0.0, (mean - best.mean) / mean))
    return RoomSummary(
        room=room,
        strategy=room_strategy(room, settings)[0],
        trials=int(r.n or 0),
        last_trial_at=last,
        machines=machines,
        best_measured=best,
        **out,
    )
