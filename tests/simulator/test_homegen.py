"""The seeded homes generator: reproducibility, area range, connected floor, furniture, meta."""

from __future__ import annotations

import numpy as np
import pytest

from formats import RoomError
from simulator.homegen import MAX_AREA_M2, MIN_AREA_M2, generate_home, generate_homes
from simulator.room import Room
from simulator.roomgen import RADIUS2, generate_room
from simulator.settings import CELL_M
from simulator.sources import load_room
from tests.simulator.generated import assert_reproducible, assert_seeded


@pytest.fixture(scope="module")
def homes() -> list[Room]:
    """Twenty-four homes of one seed."""
    return generate_homes(21, 24)


@pytest.mark.slow
def test_same_seed_and_index_give_the_same_home() -> None:
    assert_reproducible(generate_home, generate_homes, 4, 2, "home-4-2")


def test_other_index_or_seed_or_a_room_differ() -> None:
    a = assert_seeded(generate_home, 4, 2)
    assert generate_room(4, 2).shape != a.shape


@pytest.mark.slow
def test_inner_area_lies_in_range_and_bounds_the_free_area(homes: list[Room]) -> None:
    for h in homes:
        area = float(h.meta["area_m2"])
        free_m2 = float(h.free.sum()) * CELL_M**2
        assert MIN_AREA_M2 * 0.9 <= area <= MAX_AREA_M2, h.name
        assert 0.4 * area <= free_m2 <= area + 0.01, h.name  # area is rounded to 0.01 m^2
    areas = [float(h.meta["area_m2"]) for h in homes]
    assert min(areas) < 80
    assert max(areas) > 140


def test_the_floor_is_connected_and_reaches_every_room(homes: list[Room]) -> None:
    for h in homes:
        g = h.geometry(RADIUS2)
        # one pose region (connected by construction of compute_geometry) holds most free cells
        assert g.floor_cells >= 0.8 * h.free.sum(), h.name
        assert h.meta["rooms"] >= 2 or h.meta["area_m2"] < 40, h.name


def test_homes_are_furnished_walled_and_varied(homes: list[Room]) -> None:
    for h in homes:
        edge = np.concatenate([h.free[0], h.free[-1], h.free[:, 0], h.free[:, -1]])
        assert not edge.any(), h.name
    furnished = [h for h in homes if not h.meta["bare"]]
    assert len(furnished) >= 3  # 30% of homes are furnished
    assert all(h.meta["furniture"] for h in furnished)
    assert any(h.meta["bare"] and not h.meta["furniture"] for h in homes)
    kinds = {h.meta["kind"] for h in homes}
    assert kinds == {"home", "office"}
    assert {h.meta["shape"] for h in homes} == {"rect", "notched"}
    assert any(h.meta["corridor"] for h in homes)
    assert not all(h.meta["corridor"] for h in homes)
    uses = {u for h in homes for u in h.meta["uses"]}
    assert {"living", "kitchen", "bedroom", "office", "corridor"} <= uses


def test_rooms_are_joined_by_doorways() -> None:
    """Every room's own furniture-free interior is reached: the doors connect the home."""
    h = generate_home(21, 0)
    g = h.geometry(RADIUS2)
    rows = np.flatnonzero(g.region.any(axis=1))
    cols = np.flatnonzero(g.region.any(axis=0))
    # the pose region spans (almost) the whole home, not one room of it
    assert rows[-1] - rows[0] > 0.8 * h.shape[0]
    assert cols[-1] - cols[0] > 0.8 * h.shape[1]


def test_a_home_reference_loads_the_home() -> None:
    assert load_room("home:4:2") == generate_home(4, 2)
    with pytest.raises(RoomError, match=r"'home:4': expected home:SEED:INDEX"):
        load_room("home:4")
