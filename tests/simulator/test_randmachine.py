"""The random machine generator: seeded, valid, and spanning the paper's range of behaviours."""

from __future__ import annotations

import numpy as np

from formats import Drive, Spiral
from simulator.randmachine import random_machines
from simulator.roomgen import generate_room
from simulator.run import simulate
from simulator.settings import SimSettings


def test_machine_i_of_a_seed_is_always_the_same() -> None:
    a = random_machines(10, 3)
    assert a == random_machines(10, 3)
    assert random_machines(3, 3, start=7) == a[7:]
    assert a != random_machines(10, 4)


def test_distributions_match_the_documentation() -> None:
    ms = random_machines(600, 0)
    n_states = np.array([len(m.states) for m in ms])
    assert n_states.min() == 1
    assert n_states.max() == 6
    ins = [s.instruction for m in ms for s in m.states]
    spiral_share = np.mean([isinstance(i, Spiral) for i in ins])
    assert 0.30 < spiral_share < 0.40
    drives = [i for i in ins if isinstance(i, Drive)]
    assert 0.70 < np.mean([d.v > 0 for d in drives]) < 0.80
    assert 0.15 < np.mean([d.w == 0 for d in drives]) < 0.25
    assert all(0.8 <= abs(i.v0) <= 4.0 for i in ins if isinstance(i, Spiral))
    n_timers = np.array([len(m.timers) for m in ms])
    assert set(n_timers) == {0, 1, 2, 3}
    secs = [t.seconds for m in ms for t in m.timers]
    assert min(secs) >= 0.2
    assert max(secs) <= 30.0
    coll = [
        any(t.from_ == s.name and t.on == "collision" for t in m.transitions)
        for m in ms
        for s in m.states
    ]
    assert 0.55 < np.mean(coll) < 0.65


def test_behaviours_span_dead_to_good() -> None:
    room = generate_room(0, 4)
    s = SimSettings(duration_s=120.0)
    cov = np.array([simulate(room, m, i, s).coverage for i, m in enumerate(random_machines(60, 2))])
    assert (cov < 0.05).mean() > 0.1  # machines that barely move exist
    assert cov.max() > 0.3  # and some that clean well
    assert np.std(cov) > 0.08


def test_distinct_draws_what_numpy_choice_draws_and_leaves_the_same_state() -> None:
    from simulator.randmachine import distinct

    for seed in range(400):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        for _ in range(10):
            n = int(a.integers(1, 7))
            b.integers(1, 7)
            u = a.random()
            b.random()
            k = 2 if n > 1 and u < 0.5 else 1
            assert distinct(b, n, k) == [int(v) for v in a.choice(n, size=k, replace=False)]
        assert a.random() == b.random()


def test_machines_are_those_of_the_generator_before_its_speed_up() -> None:
    """The SHA-256 of machines 0..499 of seed 7 (JSON, indent 2) as drawn with numpy's choice
    and a pydantic model per state, timer and transition (the tree before 2026-12-16)."""
    import hashlib

    h = hashlib.sha256()
    for m in random_machines(500, 7):
        h.update(m.to_json().encode())
    assert h.hexdigest() == "61e9a32b9efa73a9e41905b808246bfe5f44225b042027482ac1f9c20c9ca7d0"
