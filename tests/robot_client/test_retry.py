"""Backoff: bounded, growing, honouring Retry-After; given up in time; what is worth a retry."""

from __future__ import annotations

import asyncio
import time

import httpx
import pytest
from tenacity import RetryCallState, stop_after_attempt

from robot_client.api import ApiError
from robot_client.retry import RetryPolicy, retry_after_s, retryable_status


def _waits(
    policy: RetryPolicy, attempt: int, n: int, retry_after: float | None = None
) -> list[float]:
    """``n`` waits drawn after failed attempt ``attempt`` (counted from 1)."""
    loop = policy.retrying(lambda _: True, lambda _: retry_after)
    state = RetryCallState(loop, fn=None, args=(), kwargs={})
    state.attempt_number = attempt
    state.set_exception((ApiError, ApiError(503, "unavailable", "down"), None))
    return [loop.wait(state) for _ in range(n)]


def test_waits_are_jittered_below_a_growing_bound_and_the_cap() -> None:
    policy = RetryPolicy(base_s=0.1, cap_s=1.0)
    for attempt in range(1, 13):
        bound = min(1.0, 0.1 * 2 ** (attempt - 1))
        waits = _waits(policy, attempt, 200)
        assert all(0.0 <= w <= bound for w in waits)
        assert max(waits) > 0.7 * bound  # the whole range is used, not a fixed step
    assert _waits(policy, 1, 50, retry_after=3.0) == [3.0] * 50


def test_the_loop_retries_what_it_is_told_to_and_counts_its_sleeps() -> None:
    slept: list[float] = []

    async def sleep(s: float) -> None:
        slept.append(s)

    calls = 0

    async def flaky() -> str:
        nonlocal calls
        calls += 1
        if calls < 4:
            raise ApiError(503, "unavailable", "down", retry_after=0.5)
        return "ok"

    retrying = RetryPolicy().retrying(lambda e: isinstance(e, ApiError) and e.retryable,
                                      lambda e: getattr(e, "retry_after", None))  # fmt: skip
    assert asyncio.run(retrying.copy(sleep=sleep)(flaky)) == "ok"
    assert calls == 4
    assert len(slept) == 3
    assert all(s >= 0.5 for s in slept)
    calls = 0
    never = RetryPolicy().retrying(lambda _: False, lambda _: None).copy(sleep=sleep)
    with pytest.raises(ApiError, match="503 unavailable: down"):
        asyncio.run(never(flaky))
    assert calls == 1
    calls = -(10**6)
    few = retrying.copy(sleep=sleep, stop=stop_after_attempt(3))
    with pytest.raises(ApiError, match="503 unavailable: down"):
        asyncio.run(few(flaky))
    assert calls == -(10**6) + 3


def test_what_is_retried() -> None:
    assert all(retryable_status(s) for s in (429, 500, 502, 503, 504))
    assert not any(retryable_status(s) for s in (200, 201, 400, 401, 403, 404, 409, 422))
    assert ApiError(0, "network", "refused").retryable
    assert ApiError(503, "unavailable", "down").retryable
    assert not ApiError(409, "conflict", "no").retryable
    r = httpx.Response(503, headers={"Retry-After": "2"})
    assert retry_after_s(r) == 2.0
    assert retry_after_s(httpx.Response(503, headers={"Retry-After": "soon"})) is None
    assert retry_after_s(httpx.Response(503, headers={"Retry-After": "999"})) == 30.0


def test_a_request_is_given_up_after_give_up_s() -> None:
    calls = 0

    async def down() -> None:
        nonlocal calls
        calls += 1
        raise ApiError(0, "network", "refused")

    policy = RetryPolicy(base_s=0.001, cap_s=0.002, give_up_s=0.05)
    loop = policy.retrying(lambda e: isinstance(e, ApiError) and e.retryable, lambda _: None)
    t0 = time.monotonic()
    with pytest.raises(ApiError, match="cannot reach the server: refused"):
        asyncio.run(loop(down))
    assert 0.05 <= time.monotonic() - t0 < 1.0
    assert calls > 1
