"""``POST /report``: a run's coverage, stored exactly once per decision or report id."""

from __future__ import annotations

from typing import Any

from sqlalchemy import Connection, insert, select
from sqlalchemy.exc import IntegrityError

from server.db.models import Decision, Machine, Room, Trial
from server.errors import ConflictError, NotFoundError
from server.schemas import ReportCreate, TrialRead
from server.services.rooms import get_room
from server.services.tokens import Principal


def _read(row: Any) -> TrialRead:
    return TrialRead(trial_id=int(row.id), room_id=row.room_name, machine_id=int(row.machine_id),
                     coverage=float(row.coverage), decision_id=row.decision_id,
                     report_id=row.report_id)  # fmt: skip


_TRIAL = (
    Trial.id,
    Trial.room_id,
    Trial.machine_id,
    Trial.coverage,
    Trial.decision_id,
    Trial.report_id,
    Room.name.label("room_name"),
)


def record_report(
    *, conn: Connection, report: ReportCreate, principal: Principal
) -> tuple[TrialRead, bool]:
    """Store a report; returns the trial and whether it is new (False: the same report again)."""
    if report.decision_id is not None:
        d = conn.execute(
            select(Decision.room_id, Decision.machine_id).where(Decision.id == report.decision_id)
        ).first()
        if d is None:
            raise NotFoundError(f"no decision {report.decision_id!r}")
        principal.require_room(int(d.room_id))
        room_id, machine_id = int(d.room_id), int(d.machine_id)
        existing = (
            select(*_TRIAL)
            .join(Room, Room.id == Trial.room_id)
            .where(Trial.decision_id == report.decision_id)
        )
        values: dict[str, str | None] = {"decision_id": report.decision_id}
    else:
        assert report.room_id is not None
        assert report.machine_id is not None
        room = get_room(conn=conn, name=report.room_id)
        principal.require_room(room.id)
        if conn.execute(select(Machine.id).where(Machine.id == report.machine_id)).first() is None:
            raise NotFoundError(f"no machine {report.machine_id}")
        room_id, machine_id = room.id, report.machine_id
        existing = (
            select(*_TRIAL)
            .join(Room, Room.id == Trial.room_id)
            .where(Trial.room_id == room_id, Trial.report_id == report.report_id)
        )
        values = {"report_id": report.report_id}
    for _ in range(2):
        old = conn.execute(existing).first()
        if old is not None:
            if float(old.coverage) != report.coverage or int(old.machine_id) != machine_id:
                raise ConflictError(
                    "this run was already reported with another coverage or machine"
                )
            return _read(old), False
        try:
            with conn.begin_nested():
                conn.execute(
                    insert(Trial).values(room_id=room_id, machine_id=machine_id,
                                         coverage=report.coverage, **values)
                )  # fmt: skip
        except IntegrityError:
            continue  # the same report arrived twice at once: read the one stored
        row = conn.execute(existing).first()
        return _read(row), True
    raise ConflictError("could not store the report")
