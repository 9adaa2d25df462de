"""The motion model: drives, arcs, spirals, collisions, turning in place (SPEC's robot)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from formats import Machine
from simulator.footprint import disk_cells
from simulator.room import Room
from simulator.run import StartPose, Trajectory, numba_kernel, prepare, simulate
from simulator.settings import SimSettings
from tests.factories import box_room, drive, machine, spiral

S = SimSettings()
V_CELLS = S.max_speed_m_s / S.cell_m  # cells per second at full speed


def run_from(room: Room, m: Machine, pose: StartPose, settings: SimSettings = S) -> Trajectory:
    """Run from a chosen start pose (the test sets what simulate would draw)."""
    inp = dataclasses.replace(prepare(room, m, 0, settings), start=pose)
    _, _, _, _, traj = numba_kernel(inp, True)
    return Trajectory(
        traj[:, 0], traj[:, 1], traj[:, 2], traj[:, 3], traj[:, 4].astype(int), S.cell_m
    )


def test_straight_drive_moves_at_commanded_speed() -> None:
    room = box_room(200, 400)
    settings = SimSettings(duration_s=5.0)
    t = run_from(room, machine([("a", drive(0.5, 0.0))]), StartPose(50.5, 100.5, 0.0), settings)
    expected_x = 50.5 + 0.5 * V_CELLS * t.t
    np.testing.assert_allclose(t.x, expected_x, atol=1e-9)
    np.testing.assert_allclose(t.y, 100.5, atol=1e-9)
    # the path length in metres matches v * duration
    assert (t.x[-1] - t.x[0]) * S.cell_m == pytest.approx(0.5 * S.max_speed_m_s * 5.0)


def test_drive_traces_an_arc_of_radius_v_over_w() -> None:
    room = box_room(300, 300)
    v, w = 0.6, 0.05
    radius = (v * V_CELLS) / (w * S.max_turn_rad_s)  # cells
    pose = StartPose(150.5, 150.5 - radius, 0.0)  # centre of the circle at (150.5, 150.5)
    t = run_from(room, machine([("a", drive(v, w))]), pose, SimSettings(duration_s=20.0))
    dist = np.hypot(t.x - 150.5, t.y - 150.5)
    np.testing.assert_allclose(dist, radius, rtol=1e-9)
    heading_rate = np.diff(np.unwrap(t.heading)) / S.tick_s
    np.testing.assert_allclose(heading_rate, w * S.max_turn_rad_s, rtol=1e-9)


def test_spiral_turn_rate_is_v0_over_sqrt_dt_plus_one() -> None:
    room = box_room(400, 400)
    v0 = 1.8
    t = run_from(
        room,
        machine([("a", spiral(v0))]),
        StartPose(200.5, 200.5, 0.0),
        SimSettings(duration_s=12.0),
    )
    rate = np.diff(np.unwrap(t.heading)) / S.tick_s
    dt_in_state = t.t[:-1]
    np.testing.assert_allclose(rate, np.minimum(v0 / np.sqrt(dt_in_state + 1.0), 12.0), rtol=1e-9)
    speed = np.hypot(np.diff(t.x), np.diff(t.y)) / S.tick_s
    # chords of arcs: a little shorter than the arc length at full speed
    assert np.all(speed <= V_CELLS + 1e-9)
    assert np.all(speed > 0.99 * V_CELLS)
    # the spiral widens: distance from its start grows over the turns (Archimedean)
    r = np.hypot(t.x - t.x[0], t.y - t.y[0])
    assert r[-60:].max() > r[:60].max()


def test_spiral_turn_rate_is_clipped_to_the_maximum() -> None:
    room = box_room(300, 300)
    t = run_from(
        room,
        machine([("a", spiral(-12.0))]),
        StartPose(150.5, 150.5, 0.0),
        SimSettings(duration_s=1.0),
    )
    rate = np.diff(np.unwrap(t.heading)) / S.tick_s
    assert rate[0] == pytest.approx(-12.0)
    assert np.all(rate >= -12.0 - 1e-9)


def test_turning_in_place_covers_exactly_the_start_disk() -> None:
    room = box_room(120, 200)
    m = machine([("spin", drive(0.0, 1.0))])
    for seed in range(5):
        r = simulate(
            room, m, seed, SimSettings(duration_s=30.0), trajectory=True, keep_covered=True
        )
        assert r.covered_cells == len(disk_cells(S.radius2_cells))
        assert r.coverage == pytest.approx(r.covered_cells / r.floor_cells)
        assert r.covered is not None
        cy, cx = int(r.start.y), int(r.start.x)
        expected = np.zeros(room.shape, bool)
        for dy, dx in disk_cells(S.radius2_cells):
            expected[cy + dy, cx + dx] = True
        assert np.array_equal(r.covered, expected)
        assert r.trajectory is not None
        assert np.all(r.trajectory.x == r.start.x)
        assert np.all(r.trajectory.y == r.start.y)


def test_collision_keeps_position_but_turns_and_fires() -> None:
    room = box_room(100, 100)
    # facing the east wall, driving into it while turning slowly
    m = machine([("a", drive(1.0, 0.001))])
    t = run_from(room, m, StartPose(85.5, 50.5, 0.0), SimSettings(duration_s=3.0))
    x_stop = t.x.max()
    assert x_stop < 100 - 2 - S.radius_cells + 1  # stopped before the disk reaches the wall
    stuck = t.x == x_stop
    assert stuck.sum() > 10
    inp = dataclasses.replace(
        prepare(room, m, 0, SimSettings(duration_s=3.0)), start=StartPose(85.5, 50.5, 0.0)
    )
    _, events, _, _, _ = numba_kernel(inp, False)
    assert events[0] > 10  # collision fired on the stuck ticks
    assert np.all(np.diff(np.unwrap(t.heading)) > 0)  # the heading kept turning


@pytest.mark.parametrize(
    ("gap_cm", "fires"), [(3.0, True), (7.0, True), (12.0, False), (20.0, False)]
)
def test_bump_sensor_fires_within_about_9_cm_of_the_rim(gap_cm: float, fires: bool) -> None:
    """Robot at rest facing the east wall with ``gap_cm`` between its rim and the wall face."""
    room = box_room(120, 200, wall=2)
    wall_face = 200 - 2  # x (cells) of the wall's inner face
    x = wall_face - (S.robot_radius_m + gap_cm / 100) / S.cell_m
    m = machine([("rest", drive(0.0, 0.0))])
    settings = SimSettings(duration_s=1.0)
    inp = dataclasses.replace(prepare(room, m, 0, settings), start=StartPose(x, 60.5, 0.0))
    _, events, _, _, _ = numba_kernel(inp, False)
    names = inp.machine.event_names
    assert events[names.index("collision")] == 0
    assert bool(events[names.index("bump1")] == settings.n_ticks) is fires
    assert bool(events[names.index("bump1")] == 0) is not fires
    # the +-45 degree probes reach less far forward
    if gap_cm >= 7.0:
        assert events[names.index("bump0")] == 0
        assert events[names.index("bump2")] == 0
