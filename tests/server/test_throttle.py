"""The token buckets of the console's login throttle."""

from __future__ import annotations

import pytest

from server.throttle import TokenBuckets, retry_after


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_burst_then_the_rate_per_key() -> None:
    clock = Clock()
    buckets = TokenBuckets(3, 0.5, clock=clock)
    assert [buckets.take("a") for _ in range(3)] == [0.0, 0.0, 0.0]
    assert buckets.take("a") == pytest.approx(2.0)  # one token every 2 s
    assert buckets.take("b") == 0.0  # another address has its own bucket
    clock.now += 1.0
    assert buckets.take("a") == pytest.approx(1.0)  # half a token back, nothing taken
    clock.now += 1.0
    assert buckets.take("a") == 0.0
    assert buckets.take("a") > 0
    clock.now += 60.0  # refilled, but never past the burst
    assert [buckets.take("a") for _ in range(4)][:3] == [0.0, 0.0, 0.0]
    assert buckets.take("a") > 0


def test_forgotten_keys_start_full_and_memory_is_bounded() -> None:
    buckets = TokenBuckets(1, 0.001, keys=2, clock=Clock())
    assert buckets.take("a") == 0.0
    assert buckets.take("a") > 0
    buckets.take("b")
    buckets.take("c")  # "a" is the least recent: forgotten
    assert buckets.take("a") == 0.0
    assert len(buckets._buckets) == 2


@pytest.mark.parametrize(("burst", "per_s"), [(0, 1.0), (1, 0.0), (1, float("nan"))])
def test_a_bucket_that_could_never_admit_is_refused(burst: int, per_s: float) -> None:
    with pytest.raises(ValueError, match="burst >= 1 and per_s > 0"):
        TokenBuckets(burst, per_s)


def test_retry_after_is_whole_seconds_rounded_up() -> None:
    assert [retry_after(s) for s in (0.01, 1.0, 1.2, 7.9)] == ["1", "1", "2", "8"]
