"""``INSERT ... ON CONFLICT DO NOTHING`` for the dialect at hand (PostgreSQL, SQLite).

A batch of the group commit inserts many rows in one statement; a row that a unique constraint
refuses (a report stored before, a trial number another process took) is skipped instead of
failing the whole transaction, and ``RETURNING`` tells which rows went in.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.sql.dml import Insert


@cache
def _insert(dialect: str, table: Any, returning: tuple[Any, ...]) -> Insert:
    make = postgresql.insert if dialect == "postgresql" else sqlite.insert
    return make(table).on_conflict_do_nothing().returning(*returning)


def insert_ignoring_conflicts(dialect: str, table: Any, *returning: Any) -> Insert:
    """The statement for ``table`` on ``dialect`` returning ``returning`` (built once each)."""
    if dialect not in ("postgresql", "sqlite"):
        raise ValueError(f"no ON CONFLICT DO NOTHING for dialect {dialect!r}")
    return _insert(dialect, table, returning)
