"""The decision's kernels against their plain twins: the same choices, bit for bit.

``recommend._decide_reference`` is a decision in numpy (everything recomputed from the room's
sums, numpy's generator); ``tests/recommend/stream_reference.py`` is the decision's random
stream on Python integers; ``np.sum`` is the kernels' sum.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from formats import stream
from recommend import RecommenderConfig, RoomHistory, build_strategy, decide
from recommend._choice import index_ties, least_tried
from recommend._decide_reference import decide_reference, room_scale
from recommend._kernels import measured_means, numpy_sum
from recommend._stream import DecisionStream
from recommend.base import Choice
from tests.recommend.stream_reference import integers as reference_integers
from tests.recommend.synthetic import make_world

EIGHT = ("random", "ucb", "recommender", "neo", "thompson", "latent", "gaussian", "mixture")


POSTERIORS = ("gaussian", "latent", "mixture")
"""Strategies whose kept posterior agrees with the twin's to rounding only."""


def _same(a: Choice, b: Choice, name: str = "") -> bool:
    """Choices equal (posteriors: the same arm, the figures within 1e-9)."""
    if name not in POSTERIORS:
        return dataclasses.astuple(a) == dataclasses.astuple(b)
    return a.arm == b.arm and all(
        abs(x - y) < 1e-9
        for x, y in zip(dataclasses.astuple(a)[1:], dataclasses.astuple(b)[1:], strict=True)
    )


@pytest.mark.parametrize("name", [*EIGHT, "neo-map"])
@pytest.mark.parametrize("level", [1.0, 0.2])
def test_a_decision_is_its_numpy_twins(name: str, level: float) -> None:
    """120 trials of every strategy: the same arm, score and estimate at every trial (bit for
    bit but for the posteriors' rounding), on a room inside the database's range and on one far
    below it (scaled: level 0.2); a history rebuilt from the sums (as the server's) decides
    alike."""
    world = make_world(3, machines=30, train_rooms=200)
    config = RecommenderConfig(min_overlap=3, k=10, c=0.01)
    predictor = config.predictor(world.R)
    strategy = build_strategy(name, config, predictor)
    h = RoomHistory(world.R.shape[1], own_row=5)
    noise = stream(9)
    for t in range(1, 121):
        fast = decide(strategy, config, "room-7", t, h)
        slow = decide_reference(strategy, config, "room-7", t, h)
        assert _same(fast, slow, name), (t, fast, slow)
        sums = zip(range(h.n_machines), h.counts, h.sums, h.sumsq, strict=True)
        rebuilt = RoomHistory.from_sums(h.n_machines, sums, own_row=5)
        assert _same(decide(strategy, config, "room-7", t, rebuilt), slow, name)
        true = world.test_means[0, fast.arm] * level
        h.update(fast.arm, float(np.clip(true + noise.normal(0, 0.1), 0, 1)))


def test_ties_are_broken_by_the_same_draws() -> None:
    """Identical machines tie: the kernel's candidates and draw are numpy's."""
    R = np.tile(np.array([0.5, 0.5, 0.4, 0.5]), (20, 1))
    config = RecommenderConfig(min_overlap=1, k=3, c=0.0)
    strategy = build_strategy("recommender", config, config.predictor(R))
    arms = set()
    for t in range(1, 40):
        h = RoomHistory(4)
        fast = decide(strategy, config, f"r{t}", t, h)
        assert _same(fast, decide_reference(strategy, config, f"r{t}", t, h))
        arms.add(fast.arm)
    assert arms == {0, 1, 3}


def test_a_nan_index_is_refused_as_before() -> None:
    ties = np.empty(3, dtype=np.intp)
    counts = np.zeros(3, dtype=np.int64)
    assert index_ties(np.array([0.1, np.nan, 0.2]), np.ones(3), counts, 1, 0.0, 0.0, ties) == 0


def test_least_tried_is_the_smallest_counts() -> None:
    counts = np.array([3, 1, 2, 1, 1], dtype=np.int64)
    out = np.empty(5, dtype=np.intp)
    k = least_tried(counts, out)
    assert list(out[:k]) == list(np.flatnonzero(counts == counts.min()))


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 100, 128, 129, 255, 256, 257, 1000, 5000])
def test_the_kernels_sum_is_numpys(n: int) -> None:
    rng = np.random.default_rng(n)
    a = rng.random(n) * 10.0 ** rng.uniform(-4, 4, n)
    assert numpy_sum(a, n) == np.sum(a)


def test_the_room_level_is_numpys() -> None:
    world = make_world(1, machines=30)
    config = RecommenderConfig(min_overlap=1)
    p = config.predictor(world.R)
    rng = np.random.default_rng(0)
    for seen in (0, 1, 5, 30):
        for scale in (0.1, 1.0, 3.0):
            obs = np.full(30, np.nan)
            idx = rng.choice(30, seen, replace=False)
            obs[idx] = world.test_means[1, idx] * scale
            assert p.room_scale(obs) == room_scale(p, obs)
    assert measured_means(np.full(3, np.nan), np.ones(3), np.empty(3))[2] == 0


@pytest.mark.parametrize(
    "keys",
    [(0, 1, "room-x"), (7, 300, "r"), (2**40 + 5, 9, "abc"), (0,), (1, 2, 3, 4, 5, 6), (0, 0, 0)],
)
def test_the_stream_is_formats_stream(keys: tuple[int | str, ...]) -> None:
    """Bounded integers from numba, then anything else from numpy's generator, replayed."""
    highs = (1, 7, 200, 2**31 + 11, 5, 2**32 - 1, 3)
    fast, slow = DecisionStream(*keys), stream(*keys)
    assert [fast.integers(h) for h in highs] == [int(slow.integers(h)) for h in highs]
    again = DecisionStream(*keys)
    assert [again.integers(h) for h in highs] == reference_integers(keys, highs)
    assert np.array_equal(fast.standard_normal(5), slow.standard_normal(5))  # type: ignore[operator]
    assert fast.integers(10) == slow.integers(10)


def test_the_stream_agrees_on_many_keys() -> None:
    for t in range(2000):
        keys = (t % 3, t, f"room-{t}")
        high = 1 + (t * 7919) % 300
        assert DecisionStream(*keys).integers(high) == int(stream(*keys).integers(high))


def test_the_stream_is_made_only_when_drawn_from() -> None:
    rng = DecisionStream(1, 2)
    assert not rng.made
    rng.integers(3)
    assert rng.made
    with pytest.raises(ValueError, match="at least one key"):
        DecisionStream()
    with pytest.raises(ValueError, match="high <= 0"):
        DecisionStream(1).integers(0)
    with pytest.raises(ValueError, match="non-negative"):
        DecisionStream(-1).integers(3)


@pytest.mark.parametrize("name", POSTERIORS)
def test_a_kept_posterior_is_rebuilt_when_the_history_jumps(name: str) -> None:
    """A history grown by two trials between decisions, or whose posterior was lost, is
    conditioned afresh: the same as the twin's."""
    world = make_world(4, machines=20, train_rooms=150)
    config = RecommenderConfig(min_overlap=2, k=10)
    strategy = build_strategy(name, config, config.predictor(world.R))
    h = RoomHistory(20)
    decide(strategy, config, "r", 1, h)
    for arm in (3, 3, 5, 7):
        h.update(arm, float(world.test_means[0, arm]))
    assert _same(decide(strategy, config, "r", 5, h), decide_reference(strategy, config, "r", 5, h),
                 name)  # fmt: skip
    h.update(1, 0.4)
    h.state.clear()
    assert _same(decide(strategy, config, "r", 6, h), decide_reference(strategy, config, "r", 6, h),
                 name)  # fmt: skip


def test_streams_interleaved_on_one_thread_keep_their_positions() -> None:
    """The thread's numpy generator lent to one stream, then another, then back."""
    a, b = DecisionStream(1, 2, "a"), DecisionStream(1, 2, "b")
    na, nb = stream(1, 2, "a"), stream(1, 2, "b")
    assert a.integers(50) == na.integers(50)
    for _ in range(3):
        assert np.array_equal(a.standard_normal(3), na.standard_normal(3))  # type: ignore[operator]
        assert b.integers(9) == nb.integers(9)
        assert np.array_equal(b.random(2), nb.random(2))  # type: ignore[operator]
        assert a.integers(7) == na.integers(7)
