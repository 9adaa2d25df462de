"""When to send a request again, and how long to wait: tenacity, configured by ``RetryPolicy``.

tenacity (rather than stamina, which is built on it) because its parts fit the policy as it is:
full-jitter exponential backoff (``wait_random_exponential``), a give-up time
(``stop_after_delay``) and a wait of our own that honours ``Retry-After``, with no process-wide
state (stamina installs logging and Prometheus hooks for every retry of the process, and its
jitter is added to the delay rather than spread over it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import httpx
from tenacity import (
    AsyncRetrying,
    RetryCallState,
    retry_if_exception,
    stop_after_delay,
    wait_random_exponential,
)

RETRY_STATUSES = frozenset({429, 500, 502, 503, 504})
"""Statuses after which the same request may succeed: overload, and the server or its database
being down or restarting."""


@dataclass(frozen=True)
class RetryPolicy:
    """Full-jitter exponential backoff: retry n waits uniform(0, min(cap, base * 2**n)).

    A request is given up once ``give_up_s`` have passed since its first attempt (the robots of
    a fleet outlast a server restart or a database restart with the default).
    """

    base_s: float = 0.05
    cap_s: float = 2.0
    give_up_s: float = 300.0

    def retrying(
        self,
        when: Callable[[BaseException], bool],
        at_least: Callable[[BaseException], float | None],
        before_sleep: Callable[[RetryCallState], None] | None = None,
    ) -> AsyncRetrying:
        """tenacity's loop: retry while ``when(error)``, waiting at least ``at_least(error)``."""
        jitter = wait_random_exponential(multiplier=self.base_s, max=self.cap_s)

        def wait(state: RetryCallState) -> float:
            error = state.outcome.exception() if state.outcome is not None else None
            floor = at_least(error) if error is not None else None
            return max(jitter(state), floor or 0.0)

        return AsyncRetrying(
            retry=retry_if_exception(when), wait=wait, stop=stop_after_delay(self.give_up_s),
            before_sleep=before_sleep, reraise=True,
        )  # fmt: skip


def retryable_status(status: int) -> bool:
    """Whether a response with this status is worth sending again."""
    return status in RETRY_STATUSES


def retry_after_s(response: httpx.Response, cap_s: float = 30.0) -> float | None:
    """The server's ``Retry-After`` in seconds (the delta form), capped; None if absent."""
    value = response.headers.get("Retry-After")
    if value is None:
        return None
    try:
        return min(max(float(value), 0.0), cap_s)
    except ValueError:
        return None
