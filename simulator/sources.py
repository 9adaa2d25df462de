"""Resolve a room reference given on a command line or in a request to a ``Room``.

A reference is ``generated:SEED:INDEX`` (room INDEX of the generator's SEED), a room file of
ours (``*.room``), or an occupancy image (``*.png``, ``*.pgm``) at a resolution in m/pixel.
"""

from __future__ import annotations

from pathlib import Path

from simulator.images import IMAGE_SUFFIXES, import_image
from simulator.room import Room, RoomError
from simulator.settings import CELL_M

ROOM_SUFFIX = ".room"


def parse_generated(ref: str) -> tuple[int, int]:
    """(seed, index) of ``generated:SEED:INDEX``."""
    parts = ref.split(":")
    if len(parts) != 3 or parts[0] != "generated":
        raise RoomError(f"{ref!r}: expected generated:SEED:INDEX")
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
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix == ROOM_SUFFIX:
        return Room.load(path)
    if suffix in IMAGE_SUFFIXES:
        return import_image(path, resolution)
    raise RoomError(
        f"{text!r}: not a room reference (generated:SEED:INDEX, a .room file, or a .png/.pgm image)"
    )
