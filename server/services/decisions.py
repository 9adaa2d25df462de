"""Decisions: the room's strategy chooses from its whole history; stored, then returned.

``decide_many`` makes the decisions of a batch of the group commit (``server.groupcommit``) in
its transaction, whatever their number, in two statements: one reads every room of the batch
with its last trial number and its history summed per machine (the reports of the same batch
included), one inserts every decision (``ON CONFLICT DO NOTHING``). Decisions of one room in one
batch take consecutive trial numbers, each chosen on the history as it stands, as if they came
one after the other. A decision that collides on (room, trial) with one another server process
committed meanwhile reads its room again and decides anew; one whose id is already stored (a
repeated report's ``next``) is that stored decision.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, bindparam, func, select
from sqlalchemy.ext.asyncio import AsyncConnection

from formats import RecommendResponse, stream
from recommend import RoomHistory, decide
from server.db import Decision, Machine, Room, RoomMachineStats, insert_ignoring_conflicts
from server.errors import ConflictError, DomainError, NotFoundError
from server.library import Library
from server.services.principals import Principal
from server.services.rooms import RoomRow, room_row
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
_NAMED = (
    select(Room.id, Room.name, Room.split, Room.origin, Room.strategy, Room.meta,
           _LAST_TRIAL.label("last_trial"))
    .where(Room.name.in_(bindparam("names", expanding=True)))
    .cte("named")
    .prefix_with("MATERIALIZED")
)  # fmt: skip
_STATE = select(
    *_NAMED.c, _STATS.machine_id, _STATS.n, _STATS.total.label("s"), _STATS.total_sq.label("ss")
).outerjoin(_STATS, _STATS.room_id == _NAMED.c.id)
"""Rooms, each with its last trial number and its history per machine, in one statement. The
rooms and their last trial numbers are a materialized CTE, so that the last trial is looked up
once per room, not once per machine of its history (as a join of the two would)."""

_COLUMNS = (Decision.id, Decision.room_id, Decision.machine_id, Decision.trial,
            Decision.strategy, Decision.predicted_coverage, Decision.score)  # fmt: skip
_STORED = (
    select(*_COLUMNS, Room.name)
    .join(Room, Room.id == Decision.room_id)
    .where(Decision.id.in_(bindparam("ids", expanding=True)))
)
_DIGESTS = select(Machine.id, Machine.sha256).where(
    Machine.id.in_(bindparam("ids", expanding=True))
)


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
    """Run the default strategy once on an empty and on a one-trial history, and draw once
    from a decision's stream.

    The first call of a numba kernel in a process loads it from numba's cache (about half a
    second here); done at start-up, no robot's request waits for it.
    """
    if not library.machine_ids:
        return
    strategy = library.strategy(*room_strategy(_DEFAULT_ROOM, settings))
    h = RoomHistory(len(library.machine_ids))
    rng = stream(0, "warm-up")
    strategy.choose(h, rng)
    h.update(0, 0.5)
    strategy.choose(h, rng)
    library.config.decision_rng("warm-up", 1).integers(2)  # the decision stream's kernels


_DEFAULT_ROOM = RoomRow(0, "", "fleet", "fleet", None, {})


@dataclass(frozen=True)
class Want:
    """A decision to make: for a room (by name), for a caller, under a decision id."""

    room_name: str
    principal: Principal
    decision_id: str


NEXT = uuid.UUID("6f1c2a4e-5b0d-4c1e-9a57-1d3c0e9b8a10")
"""The namespace of the ids of the decisions ``POST /report`` makes with ``"next": true``."""


def next_id(key: str) -> str:
    """The id of the decision that follows a report: the same report, the same next decision."""
    return str(uuid.uuid5(NEXT, key))


def new_id() -> str:
    """The id of a decision of ``POST /recommend``."""
    return str(uuid.uuid4())


class Digests:
    """Machine documents' SHA-256 by machine id, remembered (a machine's document never changes)."""

    def __init__(self, size: int = 100_000) -> None:
        self.size = size
        self._sha: dict[int, str] = {}

    async def fill(self, conn: AsyncConnection, ids: set[int]) -> None:
        """Read the digests of the ``ids`` not known yet (one statement, or none)."""
        missing = sorted(i for i in ids if i not in self._sha)
        if not missing:
            return
        if len(self._sha) + len(missing) > self.size:
            self._sha.clear()
        for machine_id, sha in await conn.execute(_DIGESTS, {"ids": missing}):
            self._sha[int(machine_id)] = str(sha)

    def get(self, machine_id: int) -> str | None:
        """A known digest."""
        return self._sha.get(machine_id)


async def room_states(
    conn: AsyncConnection, names: Sequence[str], library: Library
) -> dict[str, tuple[RoomRow, int, RoomHistory]]:
    """Each named room that exists: its row, its last trial number and its history."""
    rows: dict[str, list[Any]] = {}
    for r in await conn.execute(_STATE, {"names": sorted(set(names))}):
        rows.setdefault(str(r.name), []).append(r)
    out = {}
    for name, rs in rows.items():
        room = room_row(rs[0])
        measured = [(r.machine_id, r.n, r.s, r.ss) for r in rs if r.machine_id is not None]
        out[name] = (room, int(rs[0].last_trial), _history(library, room.id, measured))
    return out


async def read_maps(
    conn: AsyncConnection, states: dict[str, tuple[RoomRow, int, RoomHistory]],
    library: Library, settings: Settings,
) -> None:  # fmt: skip
    """Give the histories of rooms whose strategy reads maps (neo-map) their room's features."""
    for room, _, h in states.values():
        if library.strategy(*room_strategy(room, settings)).needs_maps:
            h.features = await library.room_features_async(conn, room.id)


async def stored_decisions(
    conn: AsyncConnection, ids: Sequence[str], digests: Digests
) -> dict[str, RecommendResponse]:
    """The stored decisions among ``ids``, as ``POST /recommend`` answered them."""
    if not ids:
        return {}
    rows = (await conn.execute(_STORED, {"ids": sorted(set(ids))})).all()
    await digests.fill(conn, {int(r.machine_id) for r in rows})
    return {
        str(r.id): RecommendResponse(
            decision_id=str(r.id),
            room_id=str(r.name),
            machine_id=int(r.machine_id),
            trial=int(r.trial),
            strategy=str(r.strategy),
            predicted_coverage=r.predicted_coverage,
            score=r.score,
            machine_sha256=digests.get(int(r.machine_id)),
        )
        for r in rows
    }


def _choose(
    want: Want, state: tuple[RoomRow, int, RoomHistory], trial: int, library: Library,
    settings: Settings,
) -> RecommendResponse | DomainError:  # fmt: skip
    room, _, h = state
    try:
        want.principal.require_room(room.id)
    except DomainError as exc:
        return exc
    name, overrides = room_strategy(room, settings)
    choice = decide(library.strategy(name, overrides), library.config, room.name, trial, h)
    return RecommendResponse(
        decision_id=want.decision_id, room_id=room.name,
        machine_id=library.machine_ids[choice.arm], trial=trial, strategy=name,
        predicted_coverage=choice.predicted_mean, score=choice.score,
    )  # fmt: skip


async def decide_many(
    conn: AsyncConnection, wants: Sequence[Want], *, library: Library, settings: Settings,
    digests: Digests,
) -> list[RecommendResponse | DomainError]:  # fmt: skip
    """Choose and store a decision for each want, in the open transaction of ``conn``.

    A room that does not exist is a ``NotFoundError``, a robot's room not its own a
    ``ForbiddenError``; a room whose trial number stays taken for ``RETRIES`` reads, a
    ``ConflictError``. Nothing is committed here.
    """
    out: list[RecommendResponse | DomainError] = []
    states = await room_states(conn, [w.room_name for w in wants], library)
    await read_maps(conn, states, library, settings)
    last = {name: s[1] for name, s in states.items()}
    for w in wants:
        state = states.get(w.room_name)
        if state is None:
            out.append(NotFoundError(f"no room {w.room_name!r}"))
            continue
        chosen = _choose(w, state, last[w.room_name] + 1, library, settings)
        if isinstance(chosen, RecommendResponse):
            last[w.room_name] += 1
        out.append(chosen)
    made = [(i, d) for i, d in enumerate(out) if isinstance(d, RecommendResponse)]
    stored = await _insert(conn, [d for _, d in made], states)
    for i, d in made:
        if d.decision_id not in stored:  # taken meanwhile: the id (a repeat), or the trial
            out[i] = await _again(conn, wants[i], library, settings, digests)
    await digests.fill(conn, {d.machine_id for d in out if isinstance(d, RecommendResponse)})
    return [
        d.model_copy(update={"machine_sha256": digests.get(d.machine_id)})
        if isinstance(d, RecommendResponse) else d
        for d in out
    ]  # fmt: skip


async def _insert(
    conn: AsyncConnection, made: Sequence[RecommendResponse],
    states: dict[str, tuple[RoomRow, int, RoomHistory]],
) -> set[str]:  # fmt: skip
    """Insert decisions in (room, trial) order (one order for every process: no deadlock)."""
    rows = sorted(
        ({"id": d.decision_id, "room_id": states[d.room_id][0].id, "machine_id": d.machine_id,
          "trial": d.trial, "strategy": d.strategy, "predicted_coverage": d.predicted_coverage,
          "score": d.score} for d in made),
        key=lambda r: (r["room_id"], r["trial"]),
    )  # fmt: skip
    if not rows:
        return set()
    stmt = insert_ignoring_conflicts(conn.dialect.name, Decision, Decision.id)
    return {str(i) for i in (await conn.execute(stmt, rows)).scalars()}


async def _again(
    conn: AsyncConnection, want: Want, library: Library, settings: Settings, digests: Digests
) -> RecommendResponse | DomainError:
    """One decision whose first insert stored nothing: the stored one, or decided anew."""
    for _ in range(RETRIES):
        found = await stored_decisions(conn, [want.decision_id], digests)
        if want.decision_id in found:
            return found[want.decision_id]
        states = await room_states(conn, [want.room_name], library)
        await read_maps(conn, states, library, settings)
        state = states[want.room_name]
        chosen = _choose(want, state, state[1] + 1, library, settings)
        if not isinstance(chosen, RecommendResponse) or await _insert(conn, [chosen], states):
            return chosen
    return ConflictError(f"room {want.room_name!r} is too busy: could not take a trial number")
