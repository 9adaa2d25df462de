"""The audit log: who (a token's label) changed a strategy, uploaded a machine, made a token."""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import dataclass
from typing import Any

from sqlalchemy import Connection, func, insert, select

from server.db import AuditEntry
from server.services.principals import Principal

ACTIONS = ("strategy", "machine", "token.create", "token.revoke", "evaluation", "login")


@dataclass(frozen=True)
class AuditRow:
    """One entry of the log."""

    id: int
    at: dt.datetime
    actor: str
    action: str
    target: str
    detail: str


def record(
    *,
    conn: Connection,
    principal: Principal,
    action: str,
    target: str,
    detail: dict[str, Any] | None = None,
) -> None:
    """Write one entry (in the caller's transaction, so it lands with what it records)."""
    if action not in ACTIONS:
        raise ValueError(f"unknown audit action {action!r}")
    conn.execute(
        insert(AuditEntry).values(
            token_id=principal.token_id,
            actor=principal.actor[:128],
            action=action,
            target=target[:160],
            detail=json.dumps(detail or {}, sort_keys=True),
        )
    )


def list_audit(
    *, conn: Connection, action: str | None = None, limit: int = 100, offset: int = 0
) -> tuple[int, list[AuditRow]]:
    """The total matching and one page of entries, newest first."""
    q = select(
        AuditEntry.id,
        AuditEntry.at,
        AuditEntry.actor,
        AuditEntry.action,
        AuditEntry.target,
        AuditEntry.detail,
    )
    total = select(func.count()).select_from(AuditEntry)
    if action is not None:
        q, total = q.where(AuditEntry.action == action), total.where(AuditEntry.action == action)
    rows = conn.execute(q.order_by(AuditEntry.id.desc()).limit(limit).offset(offset)).all()
    return int(conn.execute(total).scalar_one()), [
        AuditRow(int(r.id), r.at, str(r.actor), str(r.action), str(r.target), str(r.detail))
        for r in rows
    ]
