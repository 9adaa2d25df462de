"""Occupancy images (PNG, PGM) in, rooms at 2.54 cm cells out.

The pixel rule (free is white, at least 250) and the conservative resampling are
``formats.occupancy``'s, shared with the server: this module reads files and makes rooms.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from formats import MapError, RoomError, decode_free_mask
from formats import resample_free as _resample
from simulator.room import Room
from simulator.settings import CELL_M

IMAGE_SUFFIXES = (".png", ".pgm")
MAX_CELLS = 60_000_000


def read_free_mask(path: str | Path) -> npt.NDArray[np.bool_]:
    """Read an occupancy image: True where the pixel is free (white)."""
    p = Path(path)
    if p.suffix.lower() not in IMAGE_SUFFIXES:
        raise RoomError(f"{p}: unsupported image type {p.suffix!r}; use PNG or PGM")
    try:
        data = p.read_bytes()
    except FileNotFoundError as exc:
        raise RoomError(f"{p}: no such image") from exc
    except OSError as exc:
        raise RoomError(f"{p}: not a readable PNG/PGM image ({exc})") from exc
    try:
        return decode_free_mask(data)
    except MapError as exc:
        raise RoomError(f"{p}: {exc}") from None


def resample_free(
    free: npt.NDArray[np.bool_], src_m: float, dst_m: float = CELL_M
) -> npt.NDArray[np.bool_]:
    """Resample a free mask from ``src_m`` to ``dst_m`` metres per cell (conservatively)."""
    try:
        return _resample(free, src_m, dst_m, MAX_CELLS)
    except MapError as exc:
        raise RoomError(str(exc)) from None


def import_image(path: str | Path, resolution: float = CELL_M, *, name: str | None = None) -> Room:
    """Load an occupancy image at ``resolution`` metres per pixel as a room at 2.54 cm cells."""
    p = Path(path)
    free = resample_free(read_free_mask(p), resolution, CELL_M)
    if not free.any():
        raise RoomError(f"{p}: no free cell left after resampling to {CELL_M} m/cell")
    return Room(
        free=free,
        name=name or p.stem,
        origin="imported",
        cell_m=CELL_M,
        meta={"source": p.name, "source_resolution_m": resolution},
    )


@dataclass(frozen=True)
class Floorplan:
    """One row of a floorplan folder's ``index.csv``."""

    name: str
    path: Path
    resolution_m: float | None
    kind: str
    furniture: str


def read_floorplan_index(folder: str | Path) -> list[Floorplan]:
    """The maps of a folder with an ``index.csv`` (name, resolution_m_per_cell, kind, furniture)."""
    d = Path(folder)
    index = d / "index.csv"
    if not index.exists():
        raise RoomError(f"{d}: no index.csv beside the maps")
    plans = []
    with index.open(newline="") as fh:
        for row in csv.DictReader(fh):
            res = row.get("resolution_m_per_cell", "").strip()
            plans.append(
                Floorplan(
                    name=row["name"],
                    path=d / f"{row['name']}.png",
                    resolution_m=float(res) if res else None,
                    kind=row.get("kind", ""),
                    furniture=row.get("furniture", ""),
                )
            )
    return plans
