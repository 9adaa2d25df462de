"""A whole fleetrec database copied into an empty one: SQLite to PostgreSQL, or either to either.

Both databases are brought to the newest schema first; then every table of the models is copied
in foreign-key order, in chunks, in one transaction of the target, so that a failed copy leaves
the target as empty as it was. PostgreSQL's id sequences are then moved past the copied ids. A
target that holds any row, or the source itself, is refused before anything is written.
"""

from __future__ import annotations

from collections.abc import Callable

from sqlalchemy import Engine, Integer, Table, func, select, text

from formats import UserError
from server.db.engine import write_transaction
from server.db.migrate import upgrade
from server.db.models import Base

CHUNK = 5_000
"""Rows read and written at a time."""


class CopyError(UserError):
    """A copy that cannot be made (the target is not empty, or is the source)."""


def _count(engine: Engine, table: Table) -> int:
    with engine.connect() as conn:
        return int(conn.execute(select(func.count()).select_from(table)).scalar_one())


def copy_database(
    source: Engine, target: Engine, progress: Callable[[str, int], None] | None = None
) -> dict[str, int]:
    """Copy every row of ``source`` into the empty ``target``; the rows copied per table.

    ``progress(table, rows)`` is told after each table."""
    if source.url.render_as_string(hide_password=False) == target.url.render_as_string(
        hide_password=False
    ):
        raise CopyError("the target database is the source")
    upgrade(source)
    upgrade(target)
    tables = Base.metadata.sorted_tables
    for table in tables:
        if (n := _count(target, table)) > 0:
            raise CopyError(
                f"the target database is not empty ({n} rows in {table.name}): copy into a new one"
            )
    copied: dict[str, int] = {}
    with source.connect() as src, write_transaction(target) as dst:
        for table in tables:
            rows = src.execution_options(yield_per=CHUNK).execute(select(table))
            n = 0
            for chunk in rows.mappings().partitions(CHUNK):
                dst.execute(table.insert(), [dict(r) for r in chunk])
                n += len(chunk)
            copied[table.name] = n
            if progress is not None:
                progress(table.name, n)
        if dst.dialect.name == "postgresql":
            for table in tables:
                if "id" in table.c and isinstance(table.c.id.type, Integer):
                    dst.execute(
                        text(
                            f"SELECT setval(pg_get_serial_sequence('{table.name}', 'id'), "
                            f"COALESCE((SELECT MAX(id) FROM {table.name}), 0) + 1, false)"
                        )
                    )
    return copied
