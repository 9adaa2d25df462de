"""Engines for SQLite (default, WAL mode) and PostgreSQL, configured alike: synchronous ones
(sqlite3, psycopg 3) and asyncio ones (aiosqlite, asyncpg) for the robots' hot path.

SQLite transactions are real transactions: the sqlite3 driver's own ``BEGIN`` handling (which
skips ``BEGIN`` before SELECT and SAVEPOINT, so that a released savepoint commits on its own) is
switched off and SQLAlchemy emits ``BEGIN`` when a transaction starts, as SQLAlchemy's SQLite
documentation describes ("Enabling Non-Legacy SQLite Transactional Modes"). Connections in
``AUTOCOMMIT`` mode get no ``BEGIN``: each statement is its own transaction there. A
``write_transaction`` takes SQLite's write lock at its start (``BEGIN IMMEDIATE``), so that a
transaction that reads before it writes never fails on a snapshot another writer made stale.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import Connection, Engine, create_engine, event, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError
from sqlalchemy.ext.asyncio import AsyncEngine, create_async_engine


class DatabaseURLError(ValueError):
    """A database URL that fleetrec cannot use."""


def normalise_url(url: str, *, asyncio: bool = False) -> str:
    """Accept ``postgresql://`` and ``postgres://`` for psycopg 3 (``asyncio``: asyncpg, and
    aiosqlite for SQLite); refuse other back ends."""
    try:
        u = make_url(url)
    except ArgumentError as exc:
        raise DatabaseURLError(f"{url!r} is not a database URL ({exc})") from None
    backend = u.get_backend_name()
    if backend in ("postgresql", "postgres"):
        driver = "postgresql+asyncpg" if asyncio else "postgresql+psycopg"
        return u.set(drivername=driver).render_as_string(hide_password=False)
    if backend == "sqlite":
        u = u.set(drivername="sqlite+aiosqlite") if asyncio else u
        return u.render_as_string(hide_password=False)
    raise DatabaseURLError(f"{url!r}: only sqlite:/// and postgresql:// databases are supported")


BEGIN_MODE = "fleetrec_sqlite_begin"
"""The execution option that makes a SQLite transaction begin with ``BEGIN <mode>``."""


def _sqlite_connect(busy_timeout_s: float) -> Any:
    def on_connect(dbapi_conn: Any, _record: Any) -> None:
        dbapi_conn.isolation_level = None  # the driver emits no BEGIN of its own
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_s * 1000)}")
        cur.close()

    return on_connect


def _sqlite_begin(conn: Connection) -> None:
    options = conn.get_execution_options()
    if options.get("isolation_level") == "AUTOCOMMIT":
        return
    conn.exec_driver_sql(f"BEGIN {options.get(BEGIN_MODE, '')}".rstrip())


def create_db_engine(url: str, *, sqlite_busy_timeout_s: float = 30.0, **kwargs: Any) -> Engine:
    """An engine for ``url``: SQLite in WAL mode with foreign keys on, or PostgreSQL.

    ``sqlite_busy_timeout_s``: how long a SQLite statement waits for the write lock before it
    fails with "database is locked".
    """
    norm = normalise_url(url)
    if norm.startswith("sqlite"):
        kwargs.setdefault(
            "connect_args", {"check_same_thread": False, "timeout": sqlite_busy_timeout_s}
        )
        engine = create_engine(norm, **kwargs)
        event.listen(engine, "connect", _sqlite_connect(sqlite_busy_timeout_s))
        event.listen(engine, "begin", _sqlite_begin)
        return engine
    kwargs.setdefault("pool_pre_ping", True)
    return create_engine(norm, **kwargs)


def create_async_db_engine(
    url: str, *, sqlite_busy_timeout_s: float = 30.0, **kwargs: Any
) -> AsyncEngine:
    """An asyncio engine for ``url`` (asyncpg, aiosqlite), configured as ``create_db_engine``'s.

    Its statements never block the event loop: asyncpg speaks the protocol on the loop itself,
    aiosqlite runs sqlite3 on a thread of its own per connection.
    """
    norm = normalise_url(url, asyncio=True)
    if norm.startswith("sqlite"):
        kwargs.setdefault("connect_args", {"timeout": sqlite_busy_timeout_s})
        engine = create_async_engine(norm, **kwargs)
        event.listen(engine.sync_engine, "connect", _sqlite_connect(sqlite_busy_timeout_s))
        event.listen(engine.sync_engine, "begin", _sqlite_begin)
        return engine
    return create_async_engine(norm, **kwargs)


@contextmanager
def write_transaction(engine: Engine) -> Iterator[Connection]:
    """A transaction that will write: on SQLite it takes the write lock first (BEGIN IMMEDIATE)."""
    with engine.connect().execution_options(**{BEGIN_MODE: "IMMEDIATE"}) as conn, conn.begin():
        yield conn


def sync_sequences(conn: Connection) -> None:
    """On PostgreSQL, move the id sequences past the explicit ids a build inserted."""
    if conn.dialect.name != "postgresql":
        return
    for table in ("rooms", "machines"):
        conn.execute(
            text(
                f"SELECT setval(pg_get_serial_sequence('{table}', 'id'), "
                f"COALESCE((SELECT MAX(id) FROM {table}), 0) + 1, false)"
            )
        )
