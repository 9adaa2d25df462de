"""Token buckets by key: the console's login throttle (per client address).

Each key has a bucket of ``burst`` tokens that refills at ``per_s`` tokens a second; an attempt
takes one. An empty bucket refuses the attempt and says when the next token comes (the
``Retry-After`` of the 429). Buckets are kept for the most recent ``keys`` addresses only, so a
flood of addresses costs bounded memory; a forgotten bucket starts full again.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from cachetools import LRUCache


class TokenBuckets:
    """``burst`` attempts at once, then ``per_s`` a second, for each key."""

    def __init__(
        self, burst: int, per_s: float, *, keys: int = 10_000,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:  # fmt: skip
        if burst < 1 or not per_s > 0:
            raise ValueError("a token bucket needs burst >= 1 and per_s > 0")
        self.burst, self.per_s, self.clock = burst, per_s, clock
        self._buckets: LRUCache[str, tuple[float, float]] = LRUCache(maxsize=keys)
        self._lock = threading.Lock()

    def take(self, key: str) -> float:
        """Take a token of ``key``'s bucket: 0.0 if there was one, else the seconds until there
        is (nothing is taken then)."""
        now = self.clock()
        with self._lock:
            tokens, then = self._buckets.get(key, (float(self.burst), now))
            tokens = min(float(self.burst), tokens + (now - then) * self.per_s)
            if tokens >= 1.0:
                self._buckets[key] = (tokens - 1.0, now)
                return 0.0
            self._buckets[key] = (tokens, now)
            return (1.0 - tokens) / self.per_s


def retry_after(seconds: float) -> str:
    """A ``Retry-After`` value: whole seconds, rounded up, at least 1."""
    return str(max(1, math.ceil(seconds)))
