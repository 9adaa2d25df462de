"""``fleetrec rooms generate`` and ``fleetrec rooms import``."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from fleetrec.commands.config import CELL_M, add_series
from fleetrec.options import Commands, command_group, positive_float

if TYPE_CHECKING:
    from simulator import Room


def _generate(args: argparse.Namespace) -> Iterator[tuple[str, Room]]:
    from simulator import generate_room

    rooms = (generate_room(args.seed, i) for i in range(args.start, args.start + args.count))
    return ((f"{room.name}.room", room) for room in rooms)


def _import(args: argparse.Namespace) -> int:
    from simulator import import_image

    room = import_image(args.image, args.resolution)
    out = Path(args.out)
    room.save(out)
    rows, cols = room.shape
    print(f"wrote {out}: {room.name}, {cols} x {rows} cells at {room.cell_m} m")
    return 0


def register(sub: Commands) -> None:
    """Add the ``rooms`` group."""
    rs = command_group(sub, "rooms", "generate furnished rooms or import occupancy images")
    add_series(rs, "generate", "write generated rooms INDEX.. of SEED as .room files", "rooms",
               _generate)  # fmt: skip
    p = rs.add_parser("import", help="resample a PNG/PGM occupancy image to a .room file")
    p.add_argument("image", metavar="IMAGE", help="PNG or PGM, white = free")
    p.add_argument("--resolution", type=positive_float, default=CELL_M, metavar="R",
                   help="metres per pixel of the image")  # fmt: skip
    p.add_argument("--out", required=True, metavar="FILE", help="room file to write (.room)")
    p.set_defaults(run=_import)
