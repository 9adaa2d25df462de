"""Group commit: the robots' writes that arrive together are committed together.

Requests put a job on one queue and wait for its outcome; a few *lanes* (tasks on the event
loop, each with a connection of the asyncio engine) take whatever is queued, at most
``batch_max`` jobs, and run them in one transaction: one commit (one fsync) for all of them. A
job's outcome is set only once that commit returned, so a request is answered after its writes
are durable, and a job that fails (a 404, a 409) is answered its error while the others commit.

Under light load a lane takes a job as soon as it arrives (no added latency); under load the
jobs that arrive while a lane is busy form its next batch. Robots in a closed loop would then
split into two alternating groups: the lane, done with a large batch, takes the few jobs that
queued meanwhile at once, and the large group, answered a moment later, waits a whole batch for
them. So after a batch of at least ``linger_min`` jobs, a lane that finds fewer than half of
that many queued waits up to ``linger_s`` for them to arrive (the answers of the batch are on
their way back to their robots), and then takes them all in one batch. A job queued longer than
``wait_s`` is answered 503 (the database is busy): robots retry. A batch the database refuses
as a whole (a deadlock between two processes, a constraint the batch did not foresee) is run
again one job per transaction, so a job fails only for its own sake; a lost connection fails
every job of the batch with 503 (the robots retry, and a retried report is stored once).
With a ``lock`` (SQLite's ``WriterLock``), a batch's transaction begins once the lock is had.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from sqlalchemy.exc import DBAPIError, InterfaceError, OperationalError
from sqlalchemy.ext.asyncio import AsyncConnection, AsyncEngine

from server.db import DEADLINE, WriterLock
from server.errors import DomainError, UnavailableError

log = logging.getLogger("fleetrec.server")

J = TypeVar("J")

Outcome = Any | DomainError
"""What a batch gives each job: its result, or the domain error it is answered with."""
BatchFn = Callable[[AsyncConnection, Sequence[J]], Awaitable[list[Outcome]]]
"""Runs jobs inside an open transaction; one outcome per job, in order."""


@dataclass
class _Queued(Generic[J]):
    job: J
    future: asyncio.Future[Any]
    at: float = field(default_factory=time.monotonic)


class GroupCommit(Generic[J]):
    """Jobs in, outcomes out: one transaction per batch, ``lanes`` batches at once."""

    def __init__(
        self, engine: AsyncEngine, run: BatchFn[J], *, lanes: int = 1, batch_max: int = 256,
        wait_s: float = 5.0, options: dict[str, Any] | None = None, linger_s: float = 0.002,
        linger_min: int = 8, lock: WriterLock | None = None,
    ) -> None:  # fmt: skip
        self.engine, self.run = engine, run
        self.lanes, self.batch_max, self.wait_s = lanes, batch_max, wait_s
        self.linger_s, self.linger_min = linger_s, linger_min
        self.options = options or {}
        self.lock = lock
        self._queue: asyncio.Queue[_Queued[J]] = asyncio.Queue()
        self._want = 0  # queued jobs a lingering lane waits for (0: none waits)
        self._enough = asyncio.Event()
        self._tasks: list[asyncio.Task[None]] = []
        self.batches = 0
        self.jobs = 0
        self.lingered = 0

    def start(self) -> None:
        """Start the lanes (in the app's lifespan, on its loop)."""
        self._tasks = [asyncio.create_task(self._lane(), name=f"commit-{i}")
                       for i in range(self.lanes)]  # fmt: skip

    async def stop(self) -> None:
        """Stop the lanes; jobs still queued are answered 503."""
        for t in self._tasks:
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        while not self._queue.empty():
            q = self._queue.get_nowait()
            if not q.future.done():
                q.future.set_exception(UnavailableError("the server is stopping, retry"))

    async def submit(self, job: J) -> Any:
        """Queue ``job``; its outcome once its batch committed (a domain error is raised).

        Whatever holds the database, the answer comes within ``wait_s``: a job not committed by
        then is answered 503. (A batch already under way may still commit it: a report's retry
        is then answered as the same report again.)"""
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._queue.put_nowait(_Queued(job, future))
        if self._want and self._queue.qsize() >= self._want:
            self._enough.set()
        try:
            return await asyncio.wait_for(future, self.wait_s)
        except TimeoutError:
            raise UnavailableError("the database is busy, retry") from None

    async def _linger(self, last: int) -> None:
        """After a batch of ``last`` jobs: wait up to ``linger_s`` for half as many to queue."""
        want = last // 2
        if self.linger_s <= 0 or last < self.linger_min or self._queue.qsize() + 1 >= want:
            return
        if self._want:  # another lane lingers already: this one goes on
            return
        self._want = want - 1  # besides the job this lane holds
        self._enough.clear()
        try:
            await asyncio.wait_for(self._enough.wait(), self.linger_s)
        except TimeoutError:
            pass
        finally:
            self._want = 0
        self.lingered += 1

    async def _lane(self) -> None:
        last = 0
        while True:
            first = await self._queue.get()
            await self._linger(last)
            batch = [first]
            while len(batch) < self.batch_max and not self._queue.empty():
                batch.append(self._queue.get_nowait())
            last = len(batch)
            try:
                await self._batch(batch)
            except Exception:  # pragma: no cover - _batch answers every job; a lane goes on
                log.exception("a commit lane failed")

    async def _batch(self, batch: list[_Queued[J]]) -> None:
        now = time.monotonic()
        live = []
        for q in batch:
            if q.future.done():  # its request was cancelled (the client went away)
                continue
            if now - q.at > self.wait_s:
                q.future.set_exception(UnavailableError("the database is busy, retry"))
            else:
                live.append(q)
        if not live:
            return
        try:
            outcomes = await self._transaction([q.job for q in live], self._deadline(live))
        except DBAPIError as exc:
            if len(live) == 1 or exc.connection_invalidated or _busy(exc):
                _fail(live, exc)
                return
            log.warning("a batch of %d failed (%s); each job again alone", len(live), exc.orig)
            for q in live:
                if q.future.done():
                    continue
                try:
                    _answer([q], await self._transaction([q.job], self._deadline([q])))
                except Exception as one:
                    _fail([q], one)
            return
        except Exception as exc:
            _fail(live, exc)
            return
        _answer(live, outcomes)

    def _deadline(self, queued: Sequence[_Queued[J]]) -> float:
        """When the oldest of ``queued`` must have been answered."""
        return min(q.at for q in queued) + self.wait_s

    async def _transaction(self, jobs: list[J], deadline: float) -> list[Outcome]:
        """``jobs`` in one transaction, whose waits for locks end at ``deadline``."""
        left = max(0.0, deadline - time.monotonic())
        held = self.lock.held(left) if self.lock is not None else nullcontext()
        async with held, self.engine.connect() as conn:
            conn = await conn.execution_options(**self.options, **{DEADLINE: deadline})
            async with conn.begin():
                outcomes = await self.run(conn, jobs)
        self.batches += 1
        self.jobs += len(jobs)
        return outcomes


def _answer(queued: Sequence[_Queued[Any]], outcomes: Sequence[Outcome]) -> None:
    for q, out in zip(queued, outcomes, strict=True):
        if q.future.done():
            continue
        if isinstance(out, DomainError):
            q.future.set_exception(out)
        else:
            q.future.set_result(out)


LOCK_NOT_AVAILABLE = "55P03"
"""PostgreSQL's error when ``lock_timeout`` ends a wait for a lock."""
RETRYABLE_SQLSTATES = ("08", "40001", "40P01", "53", "57P", LOCK_NOT_AVAILABLE)
"""PostgreSQL's classes of errors a retry may pass: connection, serialisation, deadlock,
resources, shutdown and start-up, a lock not had within ``lock_timeout``."""


def unavailable(exc: BaseException) -> BaseException:
    """A database that is down, restarting, locked or deadlocked: a 503 the robots retry."""
    if isinstance(exc, OSError | OperationalError | InterfaceError):
        name = type(getattr(exc, "orig", None) or exc).__name__
        return UnavailableError(f"the database is unavailable, retry: {name}")
    orig = exc.orig if isinstance(exc, DBAPIError) else exc  # asyncpg's own, raised at connect
    state = str(getattr(orig, "sqlstate", None) or getattr(orig, "pgcode", None) or "")
    invalidated = isinstance(exc, DBAPIError) and exc.connection_invalidated
    if invalidated or (state and state.startswith(RETRYABLE_SQLSTATES)):
        return UnavailableError(f"the database is unavailable, retry: {type(orig).__name__}")
    return exc


def _busy(exc: DBAPIError) -> bool:
    """The database's lock could not be had in time (SQLite busy, PostgreSQL lock_timeout): no
    job of the batch would fare better alone."""
    orig = exc.orig
    state = str(getattr(orig, "sqlstate", None) or getattr(orig, "pgcode", None) or "")
    return state == LOCK_NOT_AVAILABLE or "database is locked" in str(orig)


def _fail(queued: Sequence[_Queued[Any]], exc: BaseException) -> None:
    answer = unavailable(exc)
    for q in queued:
        if not q.future.done():
            q.future.set_exception(answer)
