"""Rooms: derived geometry and our own lossless file form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from formats import RoomError
from simulator.footprint import disk_cells
from simulator.room import Room
from simulator.roomgen import generate_room
from simulator.settings import SimSettings
from tests.factories import box_room

R2 = SimSettings().radius2_cells


def test_radius_is_seven_cells() -> None:
    assert R2 == 49
    assert len(disk_cells(R2)) == 149


def test_geometry_region_floor_and_distance_field() -> None:
    room = box_room(60, 80, wall=2, pillars=False)
    g = room.geometry(R2)
    # free interior rows 2..57, cols 2..77: centres fit from 9 cells in (distance > 7)
    rows, cols = np.nonzero(g.region)
    assert rows.min() == 2 + 7
    assert rows.max() == 57 - 7
    assert cols.min() == 2 + 7
    assert cols.max() == 77 - 7
    # the disk reaches every free cell along the walls, but not into the corners
    assert g.floor[30, 2:78].all()
    assert g.floor[2:58, 40].all()
    assert not g.floor[2, 2]
    assert not g.floor[57, 77]
    assert (g.floor <= room.free).all()
    # squared distances to the nearest obstacle cell centre
    assert g.dist2[30, 2] == 1
    assert g.dist2[30, 5] == 16
    assert g.dist2[0, 0] == 0


def test_floor_excludes_corners_and_unreachable_pockets() -> None:
    free = np.zeros((80, 120), bool)
    free[2:-2, 2:-2] = True
    free[:, 60] = False  # a wall ...
    free[30:50, 60] = True  # ... with a door of 20 cells: wide enough (disk needs 15)
    free[5:9, 100:104] = False
    free[2:6, 106:118] = True
    room = Room(free)
    g = room.geometry(R2)
    assert g.region[40, 20]
    assert g.region[40, 100]
    assert g.floor.sum() < free.sum()  # corners the disk cannot reach are not floor
    assert not g.floor[2, 2]
    assert (g.floor <= free).all()
    narrow = free.copy()
    narrow[30:50, 60] = False
    narrow[36:44, 60] = True  # 8 cells: too narrow for a 15-cell disk
    g2 = Room(narrow).geometry(R2)
    assert g2.region[40, 20] != g2.region[40, 100]


def test_room_without_space_for_the_robot_is_refused() -> None:
    with pytest.raises(RoomError, match="no place where the robot fits"):
        box_room(14, 14, wall=1).geometry(R2)


def test_save_and_load_is_lossless_and_compact(tmp_path: Path) -> None:
    room = generate_room(1, 3)
    p = room.save(tmp_path / "r.room")
    back = Room.load(p)
    assert back == room
    assert np.array_equal(back.free, room.free)
    assert back.name == room.name
    assert back.origin == room.origin
    assert back.meta == room.meta
    assert p.stat().st_size < room.free.size / 8  # smaller than one bit per cell


def test_bad_room_files_are_refused(tmp_path: Path) -> None:
    (tmp_path / "junk.room").write_bytes(b"not a room")
    with pytest.raises(RoomError, match="not a fleetrec room file"):
        Room.load(tmp_path / "junk.room")
    with pytest.raises(RoomError, match="cannot read room file"):
        Room.load(tmp_path / "missing.room")
    with pytest.raises(RoomError, match="non-empty 2-D"):
        Room(np.zeros(5, bool))
