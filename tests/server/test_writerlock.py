"""SQLite's writer lock: one holder at a time across processes, a 503 after the timeout."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from server.db.writerlock import WriterLock, sqlite_writer_lock
from server.errors import UnavailableError


def test_one_holder_at_a_time_and_a_503_for_who_waits_too_long(tmp_path: Path) -> None:
    # two opens of one file conflict as two processes would (flock: per open file description)
    first, second = WriterLock(tmp_path / "db-writer.lock"), WriterLock(tmp_path / "db-writer.lock")
    order: list[str] = []

    async def go() -> None:
        async with first.held(1.0):
            order.append("first")
            with pytest.raises(UnavailableError, match="busy"):
                async with second.held(0.05):
                    order.append("never")
            waiting = asyncio.ensure_future(_hold(second, order))
            await asyncio.sleep(0.05)
            assert not waiting.done()  # it waits for the first to let go
        await waiting

    try:
        asyncio.run(go())
    finally:
        first.close()
        second.close()
    assert order == ["first", "second"]


async def _hold(lock: WriterLock, order: list[str]) -> None:
    t0 = time.monotonic()
    async with lock.held(2.0):
        order.append("second")
    assert time.monotonic() - t0 < 1.0  # woken when the first let go, not after the timeout


def test_a_lock_taken_after_its_waiter_gave_up_is_let_go(tmp_path: Path) -> None:
    first, second = WriterLock(tmp_path / "l"), WriterLock(tmp_path / "l")

    async def go() -> None:
        async with first.held(1.0):
            with pytest.raises(UnavailableError):
                async with second.held(0.02):
                    pass
        await asyncio.sleep(0.1)  # the second's thread takes the lock now, and lets it go
        async with first.held(0.5):  # so the first has it again
            pass

    try:
        asyncio.run(go())
    finally:
        first.close()
        second.close()


def test_only_sqlite_files_have_a_writer_lock(tmp_path: Path) -> None:
    lock = sqlite_writer_lock(f"sqlite:///{tmp_path / 'fleet.db'}")
    assert lock is not None
    assert lock.path == tmp_path / "fleet.db-writer.lock"
    lock.close()
    assert sqlite_writer_lock("sqlite:///:memory:") is None
    assert sqlite_writer_lock("sqlite://") is None
    assert sqlite_writer_lock("postgresql://postgres@127.0.0.1/x") is None
