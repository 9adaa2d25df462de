"""The room file (``fleetrec.room/1``): a free/obstacle grid and its scale, lossless and compact.

The grid as packed bits beside a JSON header (``format``, ``name``, ``origin``, ``cell_m``,
``shape``, ``meta``), zlib-compressed in numpy's ``.npz`` container (no pickles). The simulator's
``Room`` is written and read through these functions; anything else is refused with a
``RoomError`` naming the source.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from formats.errors import UserError

ROOM_FORMAT = "fleetrec.room/1"


class RoomError(UserError):
    """A room that cannot be made, read or used (the message names the problem)."""


@dataclass(frozen=True)
class RoomDocument:
    """What a room file holds."""

    free: npt.NDArray[np.bool_]
    name: str = "room"
    origin: str = "imported"
    cell_m: float = 0.0254
    meta: dict[str, Any] = field(default_factory=dict)


def encode_room(doc: RoomDocument) -> bytes:
    """The room file's bytes."""
    rows, cols = doc.free.shape
    header = {"format": ROOM_FORMAT, "name": doc.name, "origin": doc.origin,
              "cell_m": doc.cell_m, "shape": [int(rows), int(cols)], "meta": doc.meta}  # fmt: skip
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
        bits=np.packbits(np.ascontiguousarray(doc.free, dtype=bool).ravel()),
    )
    return buf.getvalue()


def decode_room(data: bytes, *, source: str = "room data") -> RoomDocument:
    """Inverse of ``encode_room``; refuses anything that is not a room file of ours."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            header = json.loads(z["header"].tobytes().decode())
            bits = z["bits"]
    except Exception as exc:
        raise RoomError(f"{source}: not a fleetrec room file ({exc})") from exc
    if header.get("format") != ROOM_FORMAT:
        raise RoomError(f"{source}: format is {header.get('format')!r}, expected {ROOM_FORMAT}")
    rows, cols = (int(v) for v in header["shape"])
    if bits.size * 8 < rows * cols:
        raise RoomError(f"{source}: grid data shorter than its shape {rows}x{cols}")
    free = np.unpackbits(bits)[: rows * cols].reshape(rows, cols).astype(bool)
    return RoomDocument(
        free=free,
        name=str(header.get("name", "room")),
        origin=str(header.get("origin", "imported")),
        cell_m=float(header["cell_m"]),
        meta=dict(header.get("meta", {})),
    )
