"""The group commit: jobs that arrive together share a transaction, each answered on its own."""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from pathlib import Path

import pytest
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlalchemy.ext.asyncio import AsyncConnection

from server.db.engine import create_async_db_engine
from server.errors import NotFoundError, UnavailableError
from server.groupcommit import GroupCommit, Outcome, unavailable


def test_jobs_that_arrive_together_commit_together_and_fail_alone(tmp_path: Path) -> None:
    batches: list[list[int]] = []

    async def run(conn: AsyncConnection, jobs: Sequence[int]) -> list[Outcome]:
        batches.append(list(jobs))
        await conn.execute(text("CREATE TABLE IF NOT EXISTS t (x INTEGER UNIQUE)"))
        for x in jobs:
            await conn.execute(text("INSERT INTO t VALUES (:x)"), {"x": x})
        return [NotFoundError(f"no {x}") if x == 3 else x * 10 for x in jobs]

    async def go() -> None:
        engine = create_async_db_engine(f"sqlite:///{tmp_path / 'g.db'}")
        commit: GroupCommit[int] = GroupCommit(engine, run, batch_max=4)
        commit.start()
        try:
            results = await asyncio.gather(
                *(commit.submit(x) for x in range(6)), return_exceptions=True
            )
            assert results[:3] == [0, 10, 20]
            assert isinstance(results[3], NotFoundError)
            assert results[4:] == [40, 50]
            # a batch the database refuses (x = 1 again) is run again job by job
            again = await asyncio.gather(commit.submit(1), commit.submit(7), return_exceptions=True)
            assert isinstance(again[0], IntegrityError)
            assert again[1] == 70
            async with engine.connect() as conn:
                stored = (await conn.execute(text("SELECT x FROM t ORDER BY x"))).scalars().all()
            assert stored == [0, 1, 2, 3, 4, 5, 7]
        finally:
            await commit.stop()
            await engine.dispose()

    asyncio.run(go())
    assert batches[:2] == [[0, 1, 2, 3], [4, 5]]  # queued together: batches of at most 4
    assert batches[2:] == [[1, 7], [1], [7]]  # the refused batch again, one job at a time


def test_a_database_that_is_down_is_a_503() -> None:
    async def run(conn: AsyncConnection, jobs: Sequence[int]) -> list[Outcome]:
        await conn.execute(text("SELECT 1"))
        return list(jobs)

    async def go() -> None:
        dead = create_async_db_engine("postgresql://postgres@127.0.0.1:9/nowhere")
        commit: GroupCommit[int] = GroupCommit(dead, run)
        commit.start()
        try:
            with pytest.raises(UnavailableError, match="the database is unavailable, retry"):
                await commit.submit(1)
        finally:
            await commit.stop()
            await dead.dispose()

    asyncio.run(go())


def test_what_counts_as_a_database_that_is_unavailable() -> None:
    class StartingUpError(Exception):  # as asyncpg's CannotConnectNowError, raised at connect
        sqlstate = "57P03"

    class UniqueError(Exception):
        sqlstate = "23505"

    for exc in (
        StartingUpError(),
        ConnectionRefusedError(),
        OperationalError("x", {}, StartingUpError()),
    ):
        assert isinstance(unavailable(exc), UnavailableError), exc
    bug = UniqueError()
    assert unavailable(bug) is bug  # a constraint is no reason to retry: the error stays


@pytest.mark.parametrize("linger_s", [0.0, 0.5])
def test_after_a_large_batch_a_lane_waits_for_the_robots_it_just_answered(
    tmp_path: Path, linger_s: float
) -> None:
    """Ten jobs commit; one job queued meanwhile. Six more arrive 20 ms after the ten were
    answered: a lane that lingers takes the seven together (as soon as they are there), one that
    does not commits the one alone first."""
    batches: list[list[int]] = []
    ten_done = asyncio.Event()

    async def run(conn: AsyncConnection, jobs: Sequence[int]) -> list[Outcome]:
        batches.append(list(jobs))
        await asyncio.sleep(0.05 if len(batches) == 1 else 0.0)
        return list(jobs)

    async def go() -> float:
        engine = create_async_db_engine(f"sqlite:///{tmp_path / 'l.db'}")
        commit: GroupCommit[int] = GroupCommit(engine, run, linger_s=linger_s)
        commit.start()
        try:
            ten = [asyncio.ensure_future(commit.submit(x)) for x in range(10)]
            await asyncio.sleep(0.01)  # the ten are in their transaction
            one = asyncio.ensure_future(commit.submit(10))
            await asyncio.gather(*ten)
            ten_done.set()
            t0 = asyncio.get_running_loop().time()
            await asyncio.sleep(0.02)
            six = await asyncio.gather(*(commit.submit(x) for x in range(11, 17)))
            assert await one == 10
            assert six == list(range(11, 17))
            return asyncio.get_running_loop().time() - t0
        finally:
            await commit.stop()
            await engine.dispose()

    took = asyncio.run(go())
    assert batches[0] == list(range(10))
    if linger_s:
        assert batches[1:] == [list(range(10, 17))]
        assert took < 0.3  # the lane went on once they were there, not after all of linger_s
    else:
        assert batches[1:] == [[10], list(range(11, 17))]
