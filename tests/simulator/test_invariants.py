"""Invariants of every run, checked on the trajectory against the grid (not the kernel's tables)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from formats import Machine
from simulator.footprint import disk_cells
from simulator.images import import_image, read_floorplan_index
from simulator.machine import compile_machine
from simulator.randmachine import random_machines
from simulator.reference import python_kernel
from simulator.room import Room
from simulator.roomgen import generate_room
from simulator.run import RunResult, simulate, simulate_batch
from simulator.settings import SimSettings
from tests.factories import bouncer, box_room

S = SimSettings(duration_s=60.0)
REAL_MAPS = [
    "aws_small_house",
    "aws_bookstore",
    "turtlebot3_office_raw",
    "valetudo_S8_FW1286_with_obstacles",
    "valetudo_1c_1096_fullcleanup",
    "nav2_depot",
    "houseexpo_06a0e96d04560015cb2062975f94cac4",
]


def footprint_cells(
    rows: np.ndarray, cols: np.ndarray, radius2: int
) -> tuple[np.ndarray, np.ndarray]:
    """Every (row, col) under the disk at each centre cell, by brute force."""
    d = np.array(disk_cells(radius2))
    return (rows[:, None] + d[None, :, 0]).ravel(), (cols[:, None] + d[None, :, 1]).ravel()


def check_run(room: Room, r: RunResult, radius2: int) -> None:
    assert r.trajectory is not None
    assert r.covered is not None
    rows, cols = r.trajectory.cells()
    fr, fc = footprint_cells(rows, cols, radius2)
    assert fr.min() >= 0
    assert fc.min() >= 0
    assert fr.max() < room.shape[0]
    assert fc.max() < room.shape[1]
    # the disk never overlaps an obstacle at any tick
    assert room.free[fr, fc].all()
    # covered = the union of the footprints along the trajectory, all of it floor
    union = np.zeros(room.shape, bool)
    union[fr, fc] = True
    assert np.array_equal(union, r.covered)
    assert r.covered_cells == int(union.sum())
    assert room.geometry(radius2).floor[r.covered].all()
    assert 0.0 <= r.coverage <= 1.0


def rooms() -> list[Room]:
    return [box_room(pillars=True), *(generate_room(11, i) for i in range(6))]


@pytest.fixture(scope="module")
def machines() -> list[Machine]:
    return [bouncer(), *random_machines(12, 7)]


def test_no_overlap_and_coverage_is_the_footprint_union(machines: list[Machine]) -> None:
    for i, room in enumerate(rooms()):
        for j, m in enumerate(machines):
            r = simulate(room, m, 100 * i + j, S, trajectory=True, keep_covered=True)
            check_run(room, r, S.radius2_cells)


@pytest.mark.parametrize("name", REAL_MAPS)
def test_no_overlap_on_real_maps(name: str, floorplans_dir: Path, machines: list[Machine]) -> None:
    plan = next(p for p in read_floorplan_index(floorplans_dir) if p.name == name)
    room = import_image(plan.path, plan.resolution_m or 0.0254)
    for j, m in enumerate(machines[:6]):
        r = simulate(room, m, j, S, trajectory=True, keep_covered=True)
        check_run(room, r, S.radius2_cells)


def test_coverage_never_decreases_within_a_run(machines: list[Machine]) -> None:
    room = generate_room(3, 1)
    for j, m in enumerate(machines):
        seen = [
            simulate(room, m, j, SimSettings(duration_s=d)).covered_cells
            for d in (1, 5, 20, 60, 120)
        ]
        assert seen == sorted(seen)
        r = simulate(room, m, j, SimSettings(duration_s=120), trajectory=True)
        assert r.trajectory is not None
        # the prefix of the trajectory is the shorter run's trajectory: coverage over time is a
        # running union, so it can only grow
        short = simulate(room, m, j, SimSettings(duration_s=20), trajectory=True)
        assert short.trajectory is not None
        assert np.array_equal(short.trajectory.x, r.trajectory.x[: short.trajectory.x.size])


def test_same_seed_same_trajectory_other_seed_other(machines: list[Machine]) -> None:
    room = generate_room(5, 2)
    m = bouncer()
    a = simulate(room, m, 42, S, trajectory=True)
    b = simulate(room, m, 42, S, trajectory=True)
    c = simulate(room, m, 43, S, trajectory=True)
    assert a.trajectory is not None
    assert b.trajectory is not None
    assert c.trajectory is not None
    assert np.array_equal(a.trajectory.x, b.trajectory.x)
    assert np.array_equal(a.trajectory.heading, b.trajectory.heading)
    assert a.covered_cells == b.covered_cells
    assert a.events == b.events
    assert not np.array_equal(a.trajectory.x, c.trajectory.x)
    differing = {simulate(room, mm, s, S).coverage for s in range(5) for mm in machines[:3]}
    assert len(differing) > 10


def test_numba_kernel_and_python_twin_agree_on_short_runs(machines: list[Machine]) -> None:
    short = SimSettings(duration_s=15.0)
    for i, room in enumerate(rooms()[:4]):
        for j, m in enumerate(machines):
            a = simulate(room, m, 10 * i + j, short, trajectory=True, keep_covered=True)
            b = simulate(
                room, m, 10 * i + j, short, trajectory=True, keep_covered=True, kernel=python_kernel
            )
            assert a.trajectory is not None
            assert b.trajectory is not None
            np.testing.assert_allclose(a.trajectory.x, b.trajectory.x, rtol=0, atol=1e-9)
            np.testing.assert_allclose(a.trajectory.y, b.trajectory.y, rtol=0, atol=1e-9)
            assert np.array_equal(a.trajectory.state, b.trajectory.state)
            assert a.covered is not None
            assert b.covered is not None
            assert np.array_equal(a.covered, b.covered)
            assert a.events == b.events
            assert a.transitions == b.transitions


def test_batch_entry_point_gives_each_run_exactly(machines: list[Machine]) -> None:
    short = SimSettings(duration_s=20.0)
    compiled = [compile_machine(m, short.n_bumps, short.tick_s) for m in [bouncer(), *machines]]
    for i, room in enumerate(rooms()[:3]):
        tasks = [(j, 100 * i + 7 * j + k) for j in range(len(compiled)) for k in range(2)]
        one_by_one = [simulate(room, compiled[j], seed, short).coverage for j, seed in tasks]
        assert simulate_batch(room, compiled, tasks, short).tolist() == one_by_one


def test_start_poses_are_numpys_draws_bit_for_bit() -> None:
    import random

    from simulator.reference import start_pose
    from simulator.run import start_pose as run_start_pose
    from simulator.run import start_poses

    pick = random.Random(3)
    seeds = [0, 1, 2**32 - 1, 2**32, 2**63 - 1] + [pick.getrandbits(63) for _ in range(400)]
    seeds += [pick.getrandbits(20) for _ in range(100)]
    for room in rooms()[:3]:
        g = room.geometry(S.radius2_cells)
        width = room.shape[1]
        batch = start_poses(g, width, seeds)
        for seed, (x, y, heading) in zip(seeds, batch, strict=True):
            p = start_pose(g, width, seed)
            assert (p.x, p.y, p.heading) == (x, y, heading)
            assert run_start_pose(g, width, seed) == p
