"""``POST /report``: a run's coverage, stored exactly once per decision or report id.

The hot path (a report of a decision) is one statement outside any explicit transaction: an
``INSERT ... SELECT`` from the decision, which also checks that a robot's token covers the room.
The unique constraints on the decision id and on (room, report id) make a repeat fail there; only
then, or when nothing was inserted, a second statement finds out why (200, 409, 403 or 404).
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import Connection, Float, bindparam, insert, select
from sqlalchemy.exc import IntegrityError

from formats import ReportCreate, TrialRead
from server.db.models import Decision, Machine, Trial
from server.errors import ConflictError, NotFoundError
from server.services.rooms import RoomNames, visible_room
from server.services.tokens import Principal

_RETURNING = (Trial.id, Trial.room_id, Trial.machine_id, Trial.coverage, Trial.decision_id,
              Trial.report_id)  # fmt: skip


def _from_decision(robot: bool) -> Any:
    source = select(
        Decision.room_id, Decision.machine_id, Decision.id, bindparam("coverage", type_=Float)
    ).where(Decision.id == bindparam("decision_id"))
    if robot:
        source = source.where(Decision.room_id.in_(bindparam("rooms", expanding=True)))
    return (
        insert(Trial)
        .from_select(["room_id", "machine_id", "decision_id", "coverage"], source)
        .returning(*_RETURNING)
    )


_FROM_DECISION = {False: _from_decision(False), True: _from_decision(True)}
"""The report of a decision, for operators and for robots (restricted to their rooms)."""

_OWN = insert(Trial).values(
    room_id=bindparam("room_id"), machine_id=bindparam("machine_id"),
    coverage=bindparam("coverage"), report_id=bindparam("report_id"),
).returning(*_RETURNING)  # fmt: skip
_BY_DECISION = select(*_RETURNING).where(Trial.decision_id == bindparam("decision_id"))
_BY_REPORT = select(*_RETURNING).where(
    Trial.room_id == bindparam("room_id"), Trial.report_id == bindparam("report_id")
)
_DECISION_ROOM = select(Decision.room_id).where(Decision.id == bindparam("decision_id"))
_MACHINE = select(Machine.id).where(Machine.id == bindparam("machine_id"))


def record_report(
    *, conn: Connection, report: ReportCreate, principal: Principal, names: RoomNames
) -> tuple[TrialRead, bool]:
    """Store a report; returns the trial and whether it is new (False: the same report again).

    ``conn`` should be in autocommit mode: each statement is its own transaction.
    """
    if report.decision_id is not None:
        return _report_decision(conn, report, principal, names)
    return _report_own(conn, report, principal, names)


def _report_decision(
    conn: Connection, report: ReportCreate, principal: Principal, names: RoomNames
) -> tuple[TrialRead, bool]:
    robot = not principal.is_operator
    params: dict[str, Any] = {"decision_id": report.decision_id, "coverage": report.coverage}
    if robot:
        params["rooms"] = sorted(principal.room_ids)
    try:
        row = conn.execute(_FROM_DECISION[robot], params).first()
    except IntegrityError:  # reported before: the same report, or another one
        old = conn.execute(_BY_DECISION, {"decision_id": report.decision_id}).first()
        if old is None:  # pragma: no cover - the constraint named a trial that is not there
            raise
        return _same(conn, old, report, int(old.machine_id), names), False
    if row is None:
        room_id = conn.execute(_DECISION_ROOM, {"decision_id": report.decision_id}).scalar()
        if room_id is None:
            raise NotFoundError(f"no decision {report.decision_id!r}")
        principal.require_room(int(room_id))
        raise AssertionError("unreachable: the decision exists and the caller may use its room")
    return _read(conn, row, names), True


def _report_own(
    conn: Connection, report: ReportCreate, principal: Principal, names: RoomNames
) -> tuple[TrialRead, bool]:
    assert report.room_id is not None
    assert report.machine_id is not None
    room = visible_room(conn=conn, name=report.room_id, principal=principal)
    if conn.execute(_MACHINE, {"machine_id": report.machine_id}).first() is None:
        raise NotFoundError(f"no machine {report.machine_id}")
    params = {"room_id": room.id, "machine_id": report.machine_id,
              "coverage": report.coverage, "report_id": report.report_id}  # fmt: skip
    try:
        row = conn.execute(_OWN, params).one()
    except IntegrityError:
        old = conn.execute(_BY_REPORT, params).first()
        if old is None:  # pragma: no cover
            raise
        return _same(conn, old, report, report.machine_id, names), False
    return _read(conn, row, names), True


def _same(
    conn: Connection, old: Any, report: ReportCreate, machine_id: int, names: RoomNames
) -> TrialRead:
    if float(old.coverage) != report.coverage or int(old.machine_id) != machine_id:
        raise ConflictError("this run was already reported with another coverage or machine")
    return _read(conn, old, names)


def _read(conn: Connection, row: Any, names: RoomNames) -> TrialRead:
    return TrialRead(
        trial_id=int(row.id), room_id=names.get(conn, int(row.room_id)),
        machine_id=int(row.machine_id), coverage=float(row.coverage),
        decision_id=row.decision_id, report_id=row.report_id,
    )  # fmt: skip
