"""SQLite's one writer across server processes, queued by the kernel, not by SQLite's busy handler.

Two processes that write one SQLite database take turns at its write lock. SQLite's own way,
the busy timeout, has a process that finds the lock taken sleep and try again: 1, 2, 5, 10 ...
up to 100 ms between tries, during which the lock may long be free. Measured with two server
workers at 64 clients, that halved the trials per second of one worker. ``WriterLock`` is an
exclusive ``flock`` on a file beside the database, taken before a write transaction begins: a
process that waits for it sleeps in the kernel and is woken when the holder lets go.

The lock is taken on a thread of its own (``flock`` blocks), never on the event loop. A wait
longer than the timeout is an ``UnavailableError`` (503): the lock the thread takes afterwards
is let go at once.
"""

from __future__ import annotations

import asyncio
import fcntl
import os
from collections.abc import AsyncIterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import asynccontextmanager
from pathlib import Path

from sqlalchemy.engine import make_url

from server.errors import UnavailableError


class WriterLock:
    """An exclusive lock shared by every process that opens the same ``path``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sqlite-writer-lock")

    def _take(self) -> None:
        fcntl.flock(self._fd, fcntl.LOCK_EX)

    def _let_go(self) -> None:
        fcntl.flock(self._fd, fcntl.LOCK_UN)

    @asynccontextmanager
    async def held(self, timeout_s: float) -> AsyncIterator[None]:
        """Hold the lock for the block; 503 if it is not had within ``timeout_s``."""
        taking = self._thread.submit(self._take)
        try:
            await asyncio.wait_for(asyncio.wrap_future(taking), timeout_s)
        except TimeoutError:
            taking.add_done_callback(self._release_late)
            raise UnavailableError("the database is busy, retry") from None
        try:
            yield
        finally:
            self._let_go()

    def _release_late(self, taking: Future[None]) -> None:
        if taking.exception() is None:  # taken after its waiter gave up: let go at once
            self._let_go()

    def close(self) -> None:
        """Close the file (and so let go of the lock) and stop the thread."""
        self._thread.shutdown(wait=False, cancel_futures=True)
        os.close(self._fd)


def sqlite_writer_lock(url: str) -> WriterLock | None:
    """The writer lock of a SQLite database file (beside it, ``<file>-writer.lock``); None for
    PostgreSQL and for an in-memory SQLite database."""
    u = make_url(url)
    if u.get_backend_name() != "sqlite" or not u.database or u.database == ":memory:":
        return None
    db = Path(u.database)
    return WriterLock(db.with_name(db.name + "-writer.lock"))
