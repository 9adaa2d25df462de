"""Backoff: bounded, growing, honouring Retry-After; what counts as worth a retry."""

from __future__ import annotations

import random

import httpx

from robot_client.retry import RetryPolicy, retry_after_s, retryable_error, retryable_status


def test_delays_are_jittered_below_a_growing_bound_and_the_cap() -> None:
    policy = RetryPolicy(base_s=0.1, cap_s=1.0)
    rng = random.Random(0)
    for attempt in range(12):
        bound = min(1.0, 0.1 * 2**attempt)
        delays = [policy.delay(attempt, rng) for _ in range(200)]
        assert all(0.0 <= d <= bound for d in delays)
        assert max(delays) > 0.7 * bound  # the whole range is used, not a fixed step
    assert policy.delay(0, rng, retry_after=3.0) == 3.0


def test_what_is_retried() -> None:
    assert all(retryable_status(s) for s in (429, 500, 502, 503, 504))
    assert not any(retryable_status(s) for s in (200, 201, 400, 401, 403, 404, 409, 422))
    assert retryable_error(httpx.ConnectError("refused"))
    assert retryable_error(httpx.ReadTimeout("slow"))
    assert not retryable_error(ValueError("bug"))
    r = httpx.Response(503, headers={"Retry-After": "2"})
    assert retry_after_s(r) == 2.0
    assert retry_after_s(httpx.Response(503, headers={"Retry-After": "soon"})) is None
    assert retry_after_s(httpx.Response(503, headers={"Retry-After": "999"})) == 30.0
