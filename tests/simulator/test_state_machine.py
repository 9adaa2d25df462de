"""The state machine in the kernel: timers, transitions, uniform choice over a union of targets."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import stats

from formats import Machine
from simulator.room import Room
from simulator.run import StartPose, numba_kernel, prepare, simulate
from simulator.settings import SimSettings
from tests.factories import box_room, drive, machine

REST = drive(0.0, 0.0)


def states_over_time(room: Room, m: Machine, settings: SimSettings) -> np.ndarray:
    inp = dataclasses.replace(prepare(room, m, 0, settings), start=StartPose(60.5, 60.5, 0.0))
    _, _, _, _, traj = numba_kernel(inp, True)
    return traj[:, 4].astype(int)


def test_timer_fires_after_its_duration() -> None:
    room = box_room(120, 120)
    m = machine(
        [("a", REST), ("b", drive(0.0, 0.2))],
        [("a", "t0", ["b"]), ("b", "t1", ["a"])],
        timers={"t0": 2.5, "t1": 1.0},
    )
    st = states_over_time(room, m, SimSettings(duration_s=10.0))
    # row k is the state during tick k (t = k * 0.05 s). a for 2.5 s, then b for 1 s, and so on.
    assert np.all(st[:50] == 0)
    assert st[50] == 1
    assert np.all(st[50:70] == 1)
    assert st[70] == 0
    assert np.all(st[70:120] == 0)
    assert st[120] == 1


def test_timer_fires_on_every_tick_once_elapsed() -> None:
    room = box_room(120, 120)
    m = machine([("a", REST)], timers={"t0": 1.0})  # no transition: the state never restarts
    r = simulate(room, m, 0, SimSettings(duration_s=5.0))
    assert r.events["t0"] == 100 - 20 + 1  # ticks 20..100 of 100 (in-state time >= 1 s)
    assert r.transitions == 0


def test_entering_the_same_state_restarts_its_clock() -> None:
    room = box_room(120, 120)
    m = machine([("a", REST)], [("a", "t0", ["a"])], timers={"t0": 0.5})
    r = simulate(room, m, 0, SimSettings(duration_s=5.0))
    assert r.events["t0"] == 10
    assert r.transitions == 10


def test_several_targets_are_picked_uniformly() -> None:
    room = box_room(120, 120)
    # from a, every tick: one of a, b, c, d; from b, c, d straight back to a
    m = machine(
        [("a", REST), ("b", REST), ("c", REST), ("d", REST)],
        [
            ("a", "t0", ["a", "b", "c", "d"]),
            ("b", "t0", ["a"]),
            ("c", "t0", ["a"]),
            ("d", "t0", ["a"]),
        ],
        timers={"t0": 0.05},
    )
    st = states_over_time(room, m, SimSettings(duration_s=600.0))
    after_a = st[1:][st[:-1] == 0]
    counts = np.bincount(after_a, minlength=4)
    assert counts.sum() > 5000
    assert stats.chisquare(counts).pvalue > 1e-3


def test_candidates_are_the_union_of_every_fired_events_targets() -> None:
    room = box_room(120, 120)
    # t0 -> {b} and t1 -> {b, c} fire together: the union {b, c}, so b and c at 1/2 each (not 2/3)
    m = machine(
        [("a", REST), ("b", REST), ("c", REST)],
        [("a", "t0", ["b"]), ("a", "t1", ["b", "c"]), ("b", "t0", ["a"]), ("c", "t0", ["a"])],
        timers={"t0": 0.05, "t1": 0.05},
    )
    st = states_over_time(room, m, SimSettings(duration_s=600.0))
    after_a = st[1:][st[:-1] == 0]
    counts = np.bincount(after_a, minlength=3)[1:]
    assert counts.sum() > 5000
    assert stats.binomtest(int(counts[0]), int(counts.sum()), 0.5).pvalue > 1e-3


def test_no_event_keeps_the_state() -> None:
    room = box_room(120, 120)
    m = machine([("a", drive(0.0, 0.3)), ("b", REST)], [("a", "collision", ["b"])])
    r = simulate(room, m, 0, SimSettings(duration_s=10.0), trajectory=True)
    assert r.transitions == 0
    assert r.trajectory is not None
    assert np.all(r.trajectory.state == 0)
