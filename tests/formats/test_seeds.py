"""formats.seeds: a lazy stream draws what the stream draws, and costs nothing undrawn."""

from __future__ import annotations

import numpy as np
import pytest

from formats import lazy_stream, stream
from formats.seeds import LazyStream
from recommend import RoomHistory
from recommend.base import argmax_random


def test_a_lazy_stream_draws_what_the_stream_draws() -> None:
    lazy, eager = lazy_stream(7, 3, "room-a"), stream(7, 3, "room-a")
    assert lazy.integers(1000, size=5).tolist() == eager.integers(1000, size=5).tolist()
    assert lazy.random() == eager.random()
    assert isinstance(lazy, LazyStream)
    assert lazy.made


def test_a_lazy_stream_is_made_only_when_drawn_from() -> None:
    rng = lazy_stream(1, 2)
    assert isinstance(rng, LazyStream)
    assert argmax_random(np.array([0.1, 0.9, 0.3]), rng) == 1  # no tie: no draw
    assert not rng.made
    assert argmax_random(np.array([0.9, 0.9, 0.3]), rng) in (0, 1)  # a tie draws
    assert rng.made


def test_a_lazy_stream_needs_a_key() -> None:
    with pytest.raises(ValueError, match="at least one key"):
        lazy_stream()


def test_a_decision_without_a_tie_makes_no_generator() -> None:
    from recommend._stream import DecisionStream
    from recommend.config import RecommenderConfig, build_strategy, decide

    config = RecommenderConfig(strategy="ucb")
    h = RoomHistory(3)
    for arm, cov in ((0, 0.2), (1, 0.8), (2, 0.5)):
        h.update(arm, cov)
    rng = config.decision_rng("r", 4)
    assert isinstance(rng, DecisionStream)
    choice = build_strategy("ucb", config, None).choose(h, rng)
    assert choice.arm == 1
    assert not rng.made
    assert decide(build_strategy("ucb", config, None), config, "r", 4, h).arm == 1
