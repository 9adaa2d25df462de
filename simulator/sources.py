"""Resolve a room reference given on a command line or in a request to a ``Room``.

A reference is ``generated:SEED:INDEX`` (room INDEX of the generator's SEED), ``home:SEED:INDEX``
(home INDEX of the homes generator's SEED), a room file of
ours (``*.room``), or an occupancy image (``*.png``, ``*.pgm``) at a resolution in m/pixel.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from formats import RoomError
from simulator.images import IMAGE_SUFFIXES, import_image, read_floorplan_index
from simulator.room import Room
from simulator.settings import CELL_M

ROOM_SUFFIX = ".room"


def parse_generated(ref: str, kind: str = "generated") -> tuple[int, int]:
    """(seed, index) of ``generated:SEED:INDEX`` (or ``home:SEED:INDEX`` with kind ``home``)."""
    parts = ref.split(":")
    if len(parts) != 3 or parts[0] != kind:
        raise RoomError(f"{ref!r}: expected {kind}:SEED:INDEX")
    try:
        seed, index = int(parts[1]), int(parts[2])
    except ValueError:
        raise RoomError(f"{ref!r}: SEED and INDEX must be integers") from None
    if seed < 0 or index < 0:
        raise RoomError(f"{ref!r}: SEED and INDEX must be non-negative")
    return seed, index


def load_room(ref: str | Path, resolution: float = CELL_M) -> Room:
    """The room a reference names; ``resolution`` (m/pixel) applies to images only."""
    text = str(ref)
    if text.startswith("generated:"):
        from simulator.roomgen import generate_room

        return generate_room(*parse_generated(text))
    if text.startswith("home:"):
        from simulator.homegen import generate_home

        return generate_home(*parse_generated(text, "home"))
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix == ROOM_SUFFIX:
        return Room.load(path)
    if suffix in IMAGE_SUFFIXES:
        return import_image(path, resolution)
    raise RoomError(
        f"{text!r}: not a room reference (generated:SEED:INDEX, home:SEED:INDEX, a .room file, "
        "or a .png/.pgm image)"
    )


@dataclass(frozen=True)
class RoomRef:
    """A room file or image of a folder, with the resolution to read it at."""

    name: str
    path: Path
    resolution_m: float


def folder_rooms(folder: str | Path) -> list[RoomRef]:
    """The rooms of a folder, sorted by name.

    A folder with an ``index.csv`` (as ``data/floorplans``) lists its maps and their
    resolutions there (a map of unknown scale is read at 2.54 cm per pixel); otherwise every
    ``.room`` file and every image (at 2.54 cm per pixel) of the folder counts.
    """
    d = Path(folder)
    if not d.is_dir():
        raise RoomError(f"{d}: not a folder of rooms")
    if (d / "index.csv").exists():
        refs = [RoomRef(p.name, p.path, p.resolution_m or CELL_M) for p in read_floorplan_index(d)]
    else:
        suffixes = (ROOM_SUFFIX, *IMAGE_SUFFIXES)
        refs = [RoomRef(p.stem, p, CELL_M) for p in d.iterdir() if p.suffix.lower() in suffixes]
    if not refs:
        raise RoomError(f"{d}: no .room files or PNG/PGM images")
    return sorted(refs, key=lambda r: r.name)
