"""A console change: one write transaction that records its audit entry before it commits."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import Connection

from server.db import write_transaction
from server.deps import AppState
from server.services import Principal, record


@dataclass
class Change:
    """The open transaction of a change, and what its audit entry will say it changed."""

    conn: Connection
    target: str = ""
    detail: dict[str, Any] = field(default_factory=dict)

    def about(self, target: str, **detail: Any) -> None:
        """Name what the change changed (the entry's target) and its details."""
        self.target, self.detail = target, detail


@contextmanager
def change(state: AppState, user: Principal, action: str) -> Iterator[Change]:
    """A write transaction whose block makes a change and says what it is about (``about``); the
    audit entry of ``action`` by ``user`` lands in the same transaction. A block that raises
    records nothing and commits nothing."""
    with write_transaction(state.engine) as conn:
        made = Change(conn)
        yield made
        record(conn=conn, principal=user, action=action, target=made.target, detail=made.detail)
