"""``POST /report``: a run's coverage, stored exactly once per decision or report id.

``store_reports`` stores the reports of a batch of the group commit (``server.groupcommit``) in
its transaction: one statement reads the decisions they report (and, for reports of runs a robot
chose itself, one reads their rooms and one their machines), one inserts every trial
(``ON CONFLICT DO NOTHING``: a report stored before is skipped, not an error). The unique
constraints on the decision id and on (room, report id) make a repeat store nothing; only then a
further statement reads what was stored, which answers 200 (the same report) or 409 (another).
The trigger on ``trials`` keeps ``room_machine_stats`` in the same transaction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import bindparam, select
from sqlalchemy.ext.asyncio import AsyncConnection

from formats import ReportCreate, TrialRead
from server.db import Decision, Machine, Room, Trial, insert_ignoring_conflicts
from server.errors import ConflictError, DomainError, NotFoundError
from server.services.principals import Principal

_RETURNING = (Trial.id, Trial.room_id, Trial.machine_id, Trial.coverage, Trial.decision_id,
              Trial.report_id)  # fmt: skip
_DECISIONS = (
    select(Decision.id, Decision.room_id, Decision.machine_id, Room.name)
    .join(Room, Room.id == Decision.room_id)
    .where(Decision.id.in_(bindparam("ids", expanding=True)))
)
_ROOMS = select(Room.id, Room.name).where(Room.name.in_(bindparam("names", expanding=True)))
_MACHINES = select(Machine.id).where(Machine.id.in_(bindparam("ids", expanding=True)))
_BY_DECISION = select(*_RETURNING).where(Trial.decision_id.in_(bindparam("ids", expanding=True)))
_BY_REPORT = select(*_RETURNING).where(
    Trial.room_id == bindparam("room_id"), Trial.report_id == bindparam("report_id")
)


@dataclass(frozen=True)
class Stored:
    """A report's outcome: the trial, whether it is new, and its room (id and name)."""

    trial: TrialRead
    new: bool
    room_id: int


@dataclass
class _Row:
    """A report that may be inserted: its trial row and its room's name."""

    index: int
    values: dict[str, Any]
    room_name: str

    @property
    def key(self) -> tuple[Any, ...]:
        v = self.values
        return (v["decision_id"],) if v["decision_id"] is not None else (
            v["room_id"], v["report_id"])  # fmt: skip


async def store_reports(
    conn: AsyncConnection, reports: Sequence[tuple[ReportCreate, Principal]]
) -> list[Stored | DomainError]:
    """Store each report in the open transaction of ``conn``; nothing is committed here.

    Unknown decisions and machines are ``NotFoundError``; a robot's report for a room not its
    own (or one that does not exist) a ``ForbiddenError``; another report of a run reported
    before a ``ConflictError``. Such a report writes nothing.
    """
    out: list[Stored | DomainError | None] = [None] * len(reports)
    rows = await _rows(conn, reports, out)
    stmt = insert_ignoring_conflicts(conn.dialect.name, Trial, *_RETURNING)
    ordered = sorted(rows, key=lambda r: (r.values["room_id"], r.values["machine_id"]))
    inserted: dict[tuple[Any, ...], Any] = {}
    if ordered:  # in (room, machine) order: the trigger locks their aggregates in one order
        for t in await conn.execute(stmt, [r.values for r in ordered]):
            key = (t.decision_id,) if t.decision_id is not None else (t.room_id, t.report_id)
            inserted[key] = t
    repeats = []
    for r in rows:
        t = inserted.pop(r.key, None)
        if t is None:  # stored before (or by another report of this batch)
            repeats.append(r)
        else:
            out[r.index] = Stored(_read(t, r.room_name), True, int(t.room_id))
    for r, old in zip(repeats, await _stored(conn, repeats), strict=True):
        out[r.index] = _same(old, reports[r.index][0], r)
    return [o if o is not None else NotFoundError("nothing stored") for o in out]


async def _rows(
    conn: AsyncConnection, reports: Sequence[tuple[ReportCreate, Principal]],
    out: list[Stored | DomainError | None],
) -> list[_Row]:  # fmt: skip
    """The reports that may be stored, as rows; the others' errors go into ``out``."""
    ids = [r.decision_id for r, _ in reports if r.decision_id is not None]
    names = [r.room_id for r, _ in reports if r.decision_id is None and r.room_id is not None]
    machines = [r.machine_id for r, _ in reports if r.decision_id is None and r.machine_id]
    decisions = {str(d.id): d for d in await conn.execute(_DECISIONS, {"ids": ids})} if ids else {}
    rooms = {str(r.name): int(r.id) for r in await conn.execute(_ROOMS, {"names": names})} \
        if names else {}  # fmt: skip
    known = set((await conn.execute(_MACHINES, {"ids": machines})).scalars()) if machines else set()
    rows = []
    for i, (report, principal) in enumerate(reports):
        try:
            if report.decision_id is not None:
                d = decisions.get(report.decision_id)
                if d is None:
                    raise NotFoundError(f"no decision {report.decision_id!r}")
                principal.require_room(int(d.room_id))
                room_id, machine_id, name = int(d.room_id), int(d.machine_id), str(d.name)
            else:
                assert report.room_id is not None
                assert report.machine_id is not None
                found = rooms.get(report.room_id)
                if found is None:
                    principal.require_operator_or_room(None)
                    raise NotFoundError(f"no room {report.room_id!r}")
                principal.require_room(found)
                if report.machine_id not in known:
                    raise NotFoundError(f"no machine {report.machine_id}")
                room_id, machine_id, name = found, report.machine_id, report.room_id
        except DomainError as exc:
            out[i] = exc
            continue
        values = {"room_id": room_id, "machine_id": machine_id, "coverage": report.coverage,
                  "decision_id": report.decision_id, "report_id": report.report_id}  # fmt: skip
        rows.append(_Row(i, values, name))
    return rows


async def _stored(conn: AsyncConnection, repeats: Sequence[_Row]) -> list[Any]:
    """The stored trial of each repeated report."""
    ids = [r.values["decision_id"] for r in repeats if r.values["decision_id"] is not None]
    by_decision = {}
    if ids:
        by_decision = {
            str(t.decision_id): t for t in await conn.execute(_BY_DECISION, {"ids": ids})
        }
    out = []
    for r in repeats:
        if r.values["decision_id"] is not None:
            out.append(by_decision.get(r.values["decision_id"]))
        else:
            out.append((await conn.execute(_BY_REPORT, r.values)).first())
    return out


def _same(old: Any, report: ReportCreate, row: _Row) -> Stored | DomainError:
    if old is None:  # pragma: no cover - a constraint refused the row, yet nothing is stored
        raise RuntimeError(f"a report was refused but nothing is stored for {row.key}")
    if float(old.coverage) != report.coverage or int(old.machine_id) != row.values["machine_id"]:
        return ConflictError("this run was already reported with another coverage or machine")
    return Stored(_read(old, row.room_name), False, int(old.room_id))


def _read(row: Any, room_name: str) -> TrialRead:
    return TrialRead(
        trial_id=int(row.id), room_id=room_name, machine_id=int(row.machine_id),
        coverage=float(row.coverage), decision_id=row.decision_id, report_id=row.report_id,
    )  # fmt: skip
