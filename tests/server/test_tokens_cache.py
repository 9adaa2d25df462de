"""The token cache: robots that start at once with one token cost one look-up between them."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace
from typing import Any, cast

import pytest

from server.deps import AppState, TokenCache, principal_of
from server.errors import UnauthorizedError
from server.services.principals import Principal


def _state(answer: Principal | Exception) -> tuple[AppState, list[str]]:
    looked_up: list[str] = []

    async def read(fn: Any, /, **kwargs: Any) -> Principal:
        looked_up.append(kwargs["authorization"])
        await asyncio.sleep(0.02)  # the database's answer takes a while
        if isinstance(answer, Exception):
            raise answer
        return answer

    return cast(AppState, SimpleNamespace(tokens=TokenCache(30.0), reader=None, read=read)), (
        looked_up
    )


def test_callers_with_one_token_share_one_look_up_and_then_the_cache() -> None:
    robot = Principal("robot", frozenset({7}))
    state, looked_up = _state(robot)

    async def go() -> list[Principal]:
        first = await asyncio.gather(*(principal_of(state, "Bearer abc") for _ in range(20)))
        return [*first, await principal_of(state, "bearer  abc ")]

    assert asyncio.run(go()) == [robot] * 21
    assert looked_up == ["Bearer abc"]
    assert state.tokens.pending == {}


def test_a_failed_look_up_fails_every_caller_and_is_not_cached() -> None:
    state, looked_up = _state(UnauthorizedError("unknown token"))

    async def go() -> list[Any]:
        return await asyncio.gather(
            *(principal_of(state, "Bearer bad") for _ in range(5)), return_exceptions=True
        )

    outcomes = asyncio.run(go())
    assert all(isinstance(o, UnauthorizedError) for o in outcomes)
    assert looked_up == ["Bearer bad"]
    assert state.tokens.get("Bearer bad") is None
    assert state.tokens.pending == {}


def test_a_caller_that_goes_away_leaves_the_look_up_to_the_others() -> None:
    robot = Principal("robot", frozenset({1}))
    state, looked_up = _state(robot)

    async def go() -> Principal:
        leaving = asyncio.ensure_future(principal_of(state, "Bearer t"))
        staying = asyncio.ensure_future(principal_of(state, "Bearer t"))
        await asyncio.sleep(0.005)
        leaving.cancel()
        return await staying

    assert asyncio.run(go()) == robot
    assert looked_up == ["Bearer t"]


@pytest.mark.parametrize("header", [None, "", "Basic abc", "Bearer", "Bearer   "])
def test_no_bearer_token_is_a_401_without_a_look_up(header: str | None) -> None:
    state, looked_up = _state(Principal("operator"))
    with pytest.raises(UnauthorizedError, match="a bearer token is required"):
        asyncio.run(principal_of(state, header))
    assert looked_up == []
