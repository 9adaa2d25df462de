"""The seeded room generator: determinism, sizes, shapes, walls, furniture and reachability."""

from __future__ import annotations

import json

import numpy as np
import pytest

from simulator.room import Room
from simulator.roomgen import RADIUS2, generate_room, generate_rooms
from simulator.settings import CELL_M
from tests.simulator.generated import assert_reproducible, assert_seeded

WALL_MAX = 4  # cells


@pytest.fixture(scope="module")
def population() -> list[Room]:
    """Forty rooms of one seed."""
    return generate_rooms(11, 40)


def _core_obstacle_fraction(room: Room) -> float:
    """Obstacle share of a rect room inside its (at most 4-cell) wall: the furniture's share."""
    return float(1.0 - room.free[WALL_MAX:-WALL_MAX, WALL_MAX:-WALL_MAX].mean())


def test_same_seed_and_index_give_the_same_room() -> None:
    assert_reproducible(generate_room, generate_rooms, 3, 5, "gen-3-5")


def test_other_index_or_seed_gives_another_room() -> None:
    assert_seeded(generate_room, 3, 5)


@pytest.mark.slow
def test_sizes_are_within_range(population: list[Room]) -> None:
    slack = 2 * WALL_MAX * CELL_M
    for room in population:
        for side in room.size_m:
            assert 2.5 <= side <= 10.0 + slack, (room.name, room.size_m)


def test_both_shapes_occur_and_an_l_misses_a_corner(population: list[Room]) -> None:
    shapes = [room.meta["shape"] for room in population]
    assert 3 <= shapes.count("L") <= 25
    n = 25  # every notch is at least 0.3 of a side of at least 99 cells
    for room in population:
        if room.meta["shape"] == "L":
            f = room.free
            corners = [f[:n, :n], f[:n, -n:], f[-n:, :n], f[-n:, -n:]]
            assert any(not c.any() for c in corners), room.name


def test_border_is_a_wall_at_least_two_cells_thick(population: list[Room]) -> None:
    for room in population:
        f = room.free
        assert not f[:2].any()
        assert not f[-2:].any()
        assert not f[:, :2].any()
        assert not f[:, -2:].any()
        assert f[WALL_MAX:-WALL_MAX, WALL_MAX:-WALL_MAX].any()


def test_explicit_size_and_shape_are_honoured() -> None:
    bench = generate_room(0, 0, width_cells=300, height_cells=180, shape="rect")
    assert bench.shape == (180, 300)
    assert bench.meta["shape"] == "rect"
    assert sum(bench.meta["furniture"].values()) > 0
    assert _core_obstacle_fraction(bench) > 0
    ell = generate_room(0, 1, width_cells=250, height_cells=150, shape="L")
    assert ell.shape == (150, 250)
    assert ell.meta["shape"] == "L"
    assert generate_room(2, 0, width_cells=120).shape[1] == 120


def test_invalid_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="width_cells"):
        generate_room(0, 0, width_cells=10)
    with pytest.raises(ValueError, match="shape"):
        generate_room(0, 0, shape="round")  # type: ignore[arg-type]


def test_robot_reaches_most_of_the_free_floor(population: list[Room]) -> None:
    for room in population:
        geo = room.geometry(RADIUS2)
        assert geo.region.any()
        assert geo.floor_cells >= 0.7 * room.free.sum(), room.name


def test_rooms_are_furnished(population: list[Room]) -> None:
    assert all(sum(room.meta["furniture"].values()) > 0 for room in population)
    rect = [room for room in population if room.meta["shape"] == "rect"]
    furnished = [_core_obstacle_fraction(room) > 0.005 for room in rect]
    assert sum(furnished) >= 0.9 * len(rect)
    kinds = set().union(*(room.meta["furniture"] for room in population))
    assert {"table", "clutter", "bed", "sofa", "cabinets"} <= kinds


def test_population_spans_open_to_tight(population: list[Room]) -> None:
    density = np.array([room.meta["density"] for room in population])
    assert density.min() < 0.2
    assert density.max() > 0.8
    rect = [room for room in population if room.meta["shape"] == "rect"]
    frac = np.array([_core_obstacle_fraction(room) for room in rect])
    assert frac.min() < 0.06
    assert frac.max() > 0.2
    d = np.array([room.meta["density"] for room in rect])
    assert np.corrcoef(d, frac)[0, 1] > 0.3


def test_meta_is_json_and_survives_a_round_trip() -> None:
    room = generate_room(7, 2)
    assert json.loads(json.dumps(room.meta)) == room.meta
    back = Room.from_bytes(room.to_bytes())
    assert back == room
    assert back.meta == room.meta
    assert set(room.meta) >= {"seed", "index", "shape", "density", "furniture"}
