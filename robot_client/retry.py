"""When to try a request again, and how long to wait: jittered exponential backoff (pure)."""

from __future__ import annotations

import random
from dataclasses import dataclass

import httpx

RETRY_STATUSES = frozenset({429, 500, 502, 503, 504})
"""Statuses after which the same request may succeed: overload, and the server or its database
being down or restarting."""


@dataclass(frozen=True)
class RetryPolicy:
    """Full-jitter exponential backoff: attempt n waits uniform(0, min(cap, base * 2**n)).

    A request is given up once ``give_up_s`` have passed since its first attempt (the robots of
    a fleet outlast a server restart or a database restart with the default).
    """

    base_s: float = 0.05
    cap_s: float = 2.0
    give_up_s: float = 300.0

    def delay(self, attempt: int, rng: random.Random, retry_after: float | None = None) -> float:
        """Seconds to wait before attempt ``attempt + 1`` (``attempt`` counts from 0)."""
        d = rng.uniform(0.0, min(self.cap_s, self.base_s * 2.0**attempt))
        return max(d, retry_after or 0.0)


NO_RETRY = RetryPolicy(give_up_s=0.0)
"""One attempt only."""


def retryable_status(status: int) -> bool:
    """Whether a response with this status is worth sending again."""
    return status in RETRY_STATUSES


def retryable_error(exc: Exception) -> bool:
    """Whether a failure to get any response is worth another attempt (the network's errors)."""
    return isinstance(exc, httpx.TransportError)


def retry_after_s(response: httpx.Response, cap_s: float = 30.0) -> float | None:
    """The server's ``Retry-After`` in seconds (the delta form), capped; None if absent."""
    value = response.headers.get("Retry-After")
    if value is None:
        return None
    try:
        return min(max(float(value), 0.0), cap_s)
    except ValueError:
        return None
