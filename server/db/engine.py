"""Engines for SQLite (default, WAL mode) and PostgreSQL, configured alike: synchronous ones
(sqlite3, psycopg 3) and asyncio ones (aiosqlite, asyncpg) for the robots' hot path.

SQLite transactions are real transactions: the sqlite3 driver's own ``BEGIN`` handling (which
skips ``BEGIN`` before SELECT and SAVEPOINT, so that a released savepoint commits on its own) is
switched off and SQLAlchemy emits ``BEGIN`` when a transaction starts, as SQLAlchemy's SQLite
documentation describes ("Enabling Non-Legacy SQLite Transactional Modes"). Connections in
``AUTOCOMMIT`` mode get no ``BEGIN``: each statement is its own transaction there. A
``write_transaction`` takes SQLite's write lock at its start (``BEGIN IMMEDIATE``), so that a
transaction that reads before it writes never fails on a snapshot another writer made stale.
A transaction given a deadline (the ``DEADLINE`` execution option, or ``write_deadline`` around
the call) waits for SQLite's write lock only until then: the busy timeout of its ``BEGIN`` is what
is left of the deadline.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

from sqlalchemy import Connection, Engine, create_engine, event, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError
from sqlalchemy.ext.asyncio import AsyncEngine, create_async_engine

from formats import UserError


class DatabaseURLError(UserError):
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
DEADLINE = "fleetrec_deadline"
"""The execution option that bounds how long a SQLite transaction's ``BEGIN`` waits for the
write lock: until this ``time.monotonic()`` instant (``write_deadline`` sets it for a thread)."""
_WRITE_DEADLINE: ContextVar[float | None] = ContextVar("fleetrec_write_deadline", default=None)
_BUSY_MS = "fleetrec_busy_timeout_ms"
BUSY_SLACK_MS = 250
"""How far a connection's busy timeout may be from a deadline's before it is set again: setting it
is a statement of its own (on aiosqlite a trip to the connection's thread), so a batch that
begins with about its whole time left, the usual case, begins with ``BEGIN`` alone. Answers are
bounded exactly all the same (the group commit answers each job at its deadline)."""


@contextmanager
def write_deadline(deadline: float) -> Iterator[None]:
    """Within the block (and the worker threads it starts, which copy the context), a SQLite
    transaction's wait for the write lock ends at ``deadline`` (``time.monotonic()``)."""
    token = _WRITE_DEADLINE.set(deadline)
    try:
        yield
    finally:
        _WRITE_DEADLINE.reset(token)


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


def _sqlite_begin(busy_timeout_s: float) -> Callable[[Connection], None]:
    default_ms = int(busy_timeout_s * 1000)

    def begin(conn: Connection) -> None:
        options = conn.get_execution_options()
        if options.get("isolation_level") == "AUTOCOMMIT":
            return
        deadline = options.get(DEADLINE) or _WRITE_DEADLINE.get()
        want_ms = default_ms
        if deadline is not None:  # the lock wait ends at the deadline, whatever holds the lock
            want_ms = max(1, min(int((deadline - time.monotonic()) * 1000), default_ms))
        if abs(conn.info.get(_BUSY_MS, default_ms) - want_ms) > BUSY_SLACK_MS:
            conn.exec_driver_sql(f"PRAGMA busy_timeout={want_ms}")
            conn.info[_BUSY_MS] = want_ms
        conn.exec_driver_sql(f"BEGIN {options.get(BEGIN_MODE, '')}".rstrip())

    return begin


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
        event.listen(engine, "begin", _sqlite_begin(sqlite_busy_timeout_s))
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
        event.listen(engine.sync_engine, "begin", _sqlite_begin(sqlite_busy_timeout_s))
        return engine
    return create_async_engine(norm, **kwargs)


@contextmanager
def write_transaction(engine: Engine) -> Iterator[Connection]:
    """A transaction that will write: on SQLite it takes the write lock first (BEGIN IMMEDIATE),
    waiting for it no longer than the engine's pool timeout from now, the wait for a connection
    included (or until the ``write_deadline`` the caller set)."""
    deadline = _WRITE_DEADLINE.get()
    if deadline is None:
        timeout = getattr(engine.pool, "timeout", None)
        deadline = time.monotonic() + (float(timeout()) if callable(timeout) else 30.0)
    with (
        write_deadline(deadline),
        engine.connect().execution_options(**{BEGIN_MODE: "IMMEDIATE"}) as conn,
        conn.begin(),
    ):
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
