"""What every seeded generator of rooms promises, checked the same way for each."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from simulator.room import Room


def assert_reproducible(
    one: Callable[[int, int], Room],
    many: Callable[..., list[Room]],
    seed: int,
    index: int,
    name: str,
) -> Room:
    """``one(seed, index)`` is the same room every time, called ``name``, of origin "generated",
    and the same as in a batch ``many(seed, count, start=...)`` that holds it; returns it."""
    a, b = one(seed, index), one(seed, index)
    assert np.array_equal(a.free, b.free)
    assert a.meta == b.meta
    assert a.name == name
    assert a.origin == "generated"
    assert many(seed, 2, start=index - 1)[1] == a
    return a


def assert_seeded(one: Callable[[int, int], Room], seed: int, index: int) -> Room:
    """Another index or another seed gives another room than ``one(seed, index)``; returns it."""
    a = one(seed, index)
    assert one(seed, index + 1) != a
    assert one(seed + 1, index) != a
    return a
