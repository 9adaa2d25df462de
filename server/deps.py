"""What routes receive: the app's state and the caller's principal."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Header, Request
from sqlalchemy import Engine

from server.library import LibraryCache
from server.metrics import Metrics
from server.services.fleet import TrialCounts
from server.services.rooms import RoomNames
from server.services.tokens import Principal, authenticate
from server.settings import Settings

T = TypeVar("T")


class TokenCache:
    """Principals of recently seen tokens, for ``ttl_s`` seconds (a revocation takes that long)."""

    def __init__(self, ttl_s: float, size: int = 10_000) -> None:
        self.ttl_s, self.size = ttl_s, size
        self._seen: dict[str, tuple[float, Principal]] = {}

    def get(self, authorization: str | None) -> Principal | None:
        """The cached principal of a header, if fresh."""
        if authorization is None or self.ttl_s <= 0:
            return None
        hit = self._seen.get(authorization)
        if hit is None or time.monotonic() - hit[0] > self.ttl_s:
            return None
        return hit[1]

    def put(self, authorization: str | None, principal: Principal) -> None:
        """Remember a header's principal."""
        if authorization is None or self.ttl_s <= 0:
            return
        if len(self._seen) >= self.size:
            self._seen.clear()
        self._seen[authorization] = (time.monotonic(), principal)

    def clear(self) -> None:
        """Forget every cached principal (after a revocation, in this process at once)."""
        self._seen.clear()


@dataclass
class AppState:
    """Everything one app instance owns, built in its lifespan."""

    settings: Settings
    engine: Engine
    library: LibraryCache
    metrics: Metrics
    tokens: TokenCache
    names: RoomNames = field(default_factory=RoomNames)
    charts: dict[str, bytes] = field(default_factory=dict)
    """The console's charts this process drew, by ETag."""
    memo: dict[str, tuple[float, Any]] = field(default_factory=dict)
    trial_counts: TrialCounts = field(default_factory=TrialCounts)
    """Every room's trial count, for the console's rooms sorted by trials."""

    def remember(self, key: str, ttl_s: float, compute: Callable[[], T]) -> T:
        """``compute()``, or its result of less than ``ttl_s`` seconds ago (whole-table counts)."""
        hit = self.memo.get(key)
        now = time.monotonic()
        if hit is not None and now - hit[0] < ttl_s:
            value: T = hit[1]
            return value
        out = compute()
        self.memo[key] = (now, out)
        return out


async def get_state(request: Request) -> AppState:
    """The app's state."""
    state: AppState = request.app.state.fleetrec
    return state


State = Annotated[AppState, Depends(get_state)]


async def get_principal(
    state: State, authorization: Annotated[str | None, Header()] = None
) -> Principal:
    """The caller, from its bearer token (401 without a valid one); known tokens are cached.

    A coroutine, so that FastAPI does not send it to the thread pool: a hit costs a dict look-up
    and a miss one indexed query, which may as well run on the event loop.
    """
    hit = state.tokens.get(authorization)
    if hit is not None:
        return hit
    with state.engine.connect() as conn:
        principal = authenticate(conn=conn, authorization=authorization)
    state.tokens.put(authorization, principal)
    return principal


Caller = Annotated[Principal, Depends(get_principal)]
