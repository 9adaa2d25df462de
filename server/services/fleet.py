"""Rooms as operators see them, a page at a time in a handful of statements.

One statement reads a page of rooms with their trial counts and last trial times, one the
page's trials summed per (room, machine); the kNN then predicts each room of the page from its
sums. ``GET /rooms`` and the console's rooms page both call ``room_summaries``.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, func, literal, select

from formats import SPLITS, is_room_id
from recommend import STRATEGIES
from server.db import Room, Trial
from server.db import RoomMachineStats as S
from server.errors import InvalidError
from server.library import Library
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
        if self.split is not None and self.split not in SPLITS:
            raise InvalidError(f"split: unknown split {self.split!r} (train, test or fleet)")
        if self.strategy is not None and self.strategy not in STRATEGIES:
            raise InvalidError(f"strategy: unknown strategy {self.strategy!r}")


@dataclass(slots=True)
class MachineMeasure:
    """A machine's measured count and mean in a room (not frozen: built by the thousand)."""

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
    cache: SummaryCache | None = None,
) -> list[RoomSummary]:
    """One page of rooms with their measurements and the kNN's best machine.

    Sorted by trials or last trial, with ``counts``, the rooms are ordered by those counts;
    with ``cache``, the summaries of rooms unchanged since they were made are reused.
    """
    if counts is not None and query.sort in ("trials", "last_trial"):
        rows = _sorted_by_counts(conn, query, settings, counts)
        return summarise(conn=conn, library=library, settings=settings, rows=rows, cache=cache)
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
    return summarise(conn=conn, library=library, settings=settings, rows=found, cache=cache)


def room_summary(
    *,
    conn: Connection,
    library: Library,
    settings: Settings,
    name: str,
    cache: SummaryCache | None = None,
) -> RoomSummary | None:
    """One room's summary by name, or None (without a query, for a name no room can have)."""
    if not is_room_id(name):
        return None
    found = conn.execute(_counted()[0].where(Room.name == name)).all()
    if not found:
        return None
    return summarise(conn=conn, library=library, settings=settings, rows=found, cache=cache)[0]


class SummaryCache:
    """Room summaries a process made, each reused while nothing it was made from has changed.

    A summary is made from the room's row (name, strategy, meta), its trials (their count and
    newest id: trials are only ever added) and the library (R, with the fleet rooms that joined
    it, and its machines: compared by a digest when a reload brings a new ``Library``); it is
    reused only while all of these are the same, so it is exact, with no time to live.
    """

    def __init__(self, size: int = 2000) -> None:
        self.size = size
        self._lock = threading.Lock()
        self._library: Library | None = None
        self._digest = b""
        self._kept: dict[int, tuple[tuple[Any, ...], RoomSummary]] = {}

    @staticmethod
    def _key(r: Any) -> tuple[Any, ...]:
        return (r.n, r.last, r.name, r.strategy, r.meta)

    @staticmethod
    def digest(library: Library) -> bytes:
        """What a library's predictions depend on, hashed (R, its fleet rows, its machines)."""
        h = hashlib.blake2b(np.ascontiguousarray(library.R).tobytes(), digest_size=16)
        h.update(repr((library.machine_ids, sorted(library.own_row.items()))).encode())
        h.update(library.config.model_dump_json().encode())
        return h.digest()

    def _use(self, library: Library) -> None:
        if library is not self._library:
            digest = self.digest(library)
            if digest != self._digest:
                self._digest, self._kept = digest, {}
            self._library = library

    def hits(self, library: Library, rows: Sequence[Any]) -> dict[int, RoomSummary]:
        """The kept summaries of ``rows`` that are still exact, by room id."""
        with self._lock:
            self._use(library)
            found = ((int(r.id), self._key(r)) for r in rows)
            return {i: hit[1] for i, k in found if (hit := self._kept.get(i)) and hit[0] == k}

    def keep(self, library: Library, rows: Sequence[Any], made: Sequence[RoomSummary]) -> None:
        """Keep the summaries ``made`` of ``rows`` (all forgotten when too many are kept)."""
        with self._lock:
            self._use(library)
            if len(rows) > self.size // 2:
                return
            if len(self._kept) + len(rows) > self.size:
                self._kept = {}
            for r, s in zip(rows, made, strict=True):
                self._kept[int(r.id)] = (self._key(r), s)


def summarise(
    *,
    conn: Connection,
    library: Library,
    settings: Settings,
    rows: Sequence[Any],
    cache: SummaryCache | None = None,
) -> list[RoomSummary]:
    """Summaries of room rows (with ``n`` and ``last``), those of ``cache`` that still hold
    and the others made from their sums (``_made``)."""
    hits = cache.hits(library, rows) if cache is not None else {}
    todo = [r for r in rows if int(r.id) not in hits]
    made = _made(conn, library, settings, todo)
    if cache is not None:
        cache.keep(library, todo, made)
    new = {int(r.id): s for r, s in zip(todo, made, strict=True)}
    return [hits.get(int(r.id)) or new[int(r.id)] for r in rows]


def _made(
    conn: Connection, library: Library, settings: Settings, rows: Sequence[Any]
) -> list[RoomSummary]:
    """Summaries of room rows: their sums and their last trials' times, read.

    The sums come from ``room_machine_stats`` (migration 0002), which a trigger keeps: one
    statement for the rooms, split per room as arrays.
    """
    if not rows:
        return []
    ids = [int(r.id) for r in rows]
    lasts = [int(r.last) for r in rows if r.last is not None]
    when: dict[int, dt.datetime] = {}
    if lasts:
        when = dict(
            conn.execute(select(Trial.id, Trial.created_at).where(Trial.id.in_(lasts))).all()
        )
    sums = np.empty((0, 3))
    if ids:
        q = (
            select(S.room_id, S.machine_id, S.n, S.total)
            .where(S.room_id.in_(ids), S.n > 0)
            .order_by(S.room_id, S.machine_id)
        )  # the sums the trigger keeps per (room, machine): no trial is read
        data = conn.execute(q).all()
        if data:
            sums = np.array([tuple(x) for x in data], dtype=np.float64)
    room_of = sums[:, 0].astype(np.int64) if len(sums) else np.empty(0, np.int64)
    starts = np.searchsorted(room_of, ids, side="left")
    ends = np.searchsorted(room_of, ids, side="right")
    cols = _columns(library, sums[:, 1].astype(np.int64) if len(sums) else np.empty(0, np.int64))
    return [
        _summary(r, sums[a:b], cols[a:b], when.get(r.last), library, settings)
        for r, a, b in zip(rows, starts.tolist(), ends.tolist(), strict=True)
    ]


def _columns(library: Library, machine_ids: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Each machine's column of R, or -1 for a machine outside the library."""
    if not machine_ids.size:
        return machine_ids
    top = max(int(machine_ids.max()), max(library.machine_ids, default=0))
    col_of = np.full(top + 1, -1, dtype=np.int64)
    for m, j in library.column.items():
        col_of[m] = j
    return col_of[machine_ids]


def _summary(
    r: Any,
    sums: npt.NDArray[np.float64],
    cols: npt.NDArray[np.int64],
    last: dt.datetime | None,
    library: Library,
    settings: Settings,
) -> RoomSummary:
    """A room from its rows of sums (machine, n, total, in machine order) and their columns."""
    room = room_row(r)
    mids, counts, means = sums[:, 1].astype(np.int64), sums[:, 2], sums[:, 2] * 0.0
    if len(sums):
        means = sums[:, 3] / counts
    machines = [
        MachineMeasure(m, c, v)
        for m, c, v in zip(mids.tolist(), counts.astype(np.int64).tolist(), means.tolist(),
                           strict=True)
    ]  # fmt: skip
    best = machines[int(np.argmax(means))] if machines else None  # the lowest id of equals
    out: dict[str, Any] = {}
    if library.machine_ids:
        obs = np.full(len(library.machine_ids), np.nan)
        known = cols >= 0
        obs[cols[known]] = means[known]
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
