"""What routes receive: the app's state and the caller's principal."""

from __future__ import annotations

import asyncio
import functools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Annotated, Any, TypeVar

import anyio
from anyio.to_thread import run_sync
from cachetools import TLRUCache, TTLCache
from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import Engine
from sqlalchemy.ext.asyncio import AsyncEngine

from server.db import write_deadline
from server.errors import UnauthorizedError, UnavailableError
from server.groupcommit import GroupCommit
from server.library import LibraryCache
from server.metrics import Metrics
from server.services import Job, Principal, SummaryCache, TrialCounts, authenticate
from server.settings import Settings
from server.throttle import TokenBuckets

T = TypeVar("T")


class TokenCache:
    """Principals of recently seen tokens, for ``ttl_s`` seconds, for the robots' hot path.

    A revocation does not wait for the cache: the hot path's batch reads the revocations of its
    jobs' tokens in its own transaction (``server.services.trials``), and every other route looks
    its caller's token up afresh (``get_principal``)."""

    def __init__(self, ttl_s: float, size: int = 10_000) -> None:
        self.ttl_s = ttl_s
        self._seen: TTLCache[str, Principal] | None = (
            TTLCache(maxsize=size, ttl=ttl_s) if ttl_s > 0 else None
        )
        self.pending: dict[str, asyncio.Future[Principal]] = {}
        """Look-ups under way, by header."""

    def get(self, authorization: str | None) -> Principal | None:
        """The cached principal of a header, if fresh."""
        if authorization is None or self._seen is None:
            return None
        return self._seen.get(authorization)

    def put(self, authorization: str | None, principal: Principal) -> None:
        """Remember a header's principal."""
        if authorization is not None and self._seen is not None:
            self._seen[authorization] = principal

    def settle(self, authorization: str, lookup: asyncio.Future[Principal]) -> None:
        """A look-up ended: remember its principal (if it found one); it is no longer pending."""
        self.pending.pop(authorization, None)
        if not lookup.cancelled() and lookup.exception() is None:
            self.put(authorization, lookup.result())

    def clear(self) -> None:
        """Forget every cached principal (after a revocation, in this process at once)."""
        if self._seen is not None:
            self._seen.clear()


def _expires(_key: str, value: tuple[float, Any], now: float) -> float:
    return now + value[0]


@dataclass
class AppState:
    """Everything one app instance owns, built in its lifespan.

    The robots' hot path (``/recommend``, ``/report``) goes through ``hot``, the group commit on
    the asyncio engine, and reads machine documents with ``areader``: no database call of theirs
    blocks the event loop. The operators' routes and the console use the synchronous engines on
    worker threads: ``engine`` writes (on SQLite one connection per process: more would only
    queue on its one write lock); ``reader`` reads (on SQLite a pool of its own, so that reads
    and ``/health`` go on while a write waits for the lock; on PostgreSQL the same engine).
    ``write`` waits at most ``lock_timeout_s`` for a turn (503 after that), ``read`` takes the
    thread pool's.
    """

    settings: Settings
    engine: Engine
    library: LibraryCache
    metrics: Metrics
    tokens: TokenCache
    reader: Engine
    writes: anyio.CapacityLimiter
    hot: GroupCommit[Job]
    areader: AsyncEngine
    logins: TokenBuckets
    """The console's login attempts by client address (``ui_login_burst``, ``ui_login_per_s``)."""
    charts: dict[str, bytes] = field(default_factory=dict)
    """The console's charts this process drew, by ETag."""
    memo: TLRUCache[str, tuple[float, Any]] = field(
        default_factory=lambda: TLRUCache(maxsize=256, ttu=_expires)
    )
    """Whole-table figures the console shows, each kept for its own time: key -> (ttl, value)."""
    memo_lock: threading.Lock = field(default_factory=threading.Lock)
    trial_counts: TrialCounts = field(default_factory=TrialCounts)
    """Every room's trial count, for the console's rooms sorted by trials."""
    summaries: SummaryCache = field(default_factory=SummaryCache)
    """The console's room summaries, each kept while its room and the library are unchanged."""

    def remember(self, key: str, ttl_s: float, compute: Callable[[], T]) -> T:
        """``compute()``, or its result of less than ``ttl_s`` seconds ago (whole-table counts)."""
        with self.memo_lock:
            hit = self.memo.get(key)
        if hit is not None:
            value: T = hit[1]
            return value
        out = compute()
        with self.memo_lock:
            self.memo[key] = (ttl_s, out)
        return out

    async def write(self, fn: Callable[..., T], /, **kwargs: Any) -> T:
        """``fn(**kwargs)`` on a worker thread, once one of the engine's connections is free; the
        wait for a connection and for the database's lock together end after ``lock_timeout_s``
        (503)."""
        deadline = time.monotonic() + self.settings.lock_timeout_s
        try:
            with anyio.fail_after(self.settings.lock_timeout_s):
                await self.writes.acquire()
        except TimeoutError:
            raise UnavailableError("the database is busy, retry") from None
        try:
            with write_deadline(deadline):  # the worker thread runs in a copy of this context
                return await run_sync(functools.partial(fn, **kwargs))
        finally:
            self.writes.release()

    async def read(self, fn: Callable[..., T], /, **kwargs: Any) -> T:
        """``fn(**kwargs)`` on a worker thread."""
        return await run_sync(functools.partial(fn, **kwargs))


async def get_state(request: Request) -> AppState:
    """The app's state."""
    state: AppState = request.app.state.fleetrec
    return state


StateDep = Annotated[AppState, Depends(get_state)]


BEARER = HTTPBearer(auto_error=False, description="a token of `fleetrec tokens create`")


def _authenticate(engine: Engine, authorization: str) -> Principal:
    with engine.connect() as conn:
        return authenticate(conn=conn, authorization=authorization)


async def principal_of(state: AppState, authorization: str | None) -> Principal:
    """The caller of an ``Authorization`` header (401 without a valid bearer token), for the
    robots' hot routes only, whose batch checks revocations itself; known tokens are cached: a hit
    costs a dict look-up on the event loop, a miss one indexed query, on a worker thread."""
    scheme, _, token = (authorization or "").partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        raise UnauthorizedError("a bearer token is required")
    key = f"Bearer {token.strip()}"
    hit = state.tokens.get(key)
    if hit is not None:
        return hit
    lookup = state.tokens.pending.get(key)
    if lookup is None:  # one look-up per token at a time: robots that start at once share it
        lookup = asyncio.ensure_future(
            state.read(_authenticate, engine=state.reader, authorization=key)
        )
        state.tokens.pending[key] = lookup
        lookup.add_done_callback(lambda done: state.tokens.settle(key, done))
    return await asyncio.shield(lookup)  # a caller that goes away leaves it to the others


async def get_principal(
    state: StateDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(BEARER)],
) -> Principal:
    """The caller, from its bearer token, looked up afresh: a token revoked a moment ago (by any
    process) is refused at once. The operators' routes are not the hot path; one indexed query
    on a worker thread is theirs to pay."""
    if credentials is None or not credentials.credentials.strip():
        raise UnauthorizedError("a bearer token is required")
    return await state.read(
        _authenticate, engine=state.reader, authorization=f"Bearer {credentials.credentials}"
    )


Caller = Annotated[Principal, Depends(get_principal)]

BEARER_SECURITY: dict[str, Any] = {"security": [{BEARER.scheme_name: []}]}
"""What ``Caller`` adds to an operation's OpenAPI, for routes that call ``robot_call``."""


async def robot_call(request: Request) -> tuple[AppState, Principal]:
    """The app's state and the caller, as ``StateDep`` and ``Caller`` give them, without
    FastAPI's dependency solving (about half of a robot request's time in the app): for the
    robots' hot routes, which declare ``openapi_extra=BEARER_SECURITY``."""
    state: AppState = request.app.state.fleetrec
    return state, await principal_of(state, request.headers.get("authorization"))
