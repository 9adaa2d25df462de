"""Rooms: a boolean free/obstacle grid at 2.54 cm cells and what the robot can do in it.

A room is only its grid and its scale; everything else is derived for a given robot radius:

- the *distance field*: the squared Euclidean distance, in cells, from each cell centre to the
  nearest obstacle cell centre (outside the grid counts as obstacle);
- the *pose region*: the largest 8-connected set of cells where the robot's centre fits, i.e.
  whose disk (the cells with squared distance <= r^2 from it) holds no obstacle cell;
- the *floor*: every cell some pose of that region puts the disk on. Coverage is counted over it;
- the *start cells*: the region's cells, from which each run draws its start uniformly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from formats import RoomDocument, RoomError, decode_room, encode_room, read_document
from simulator.morphology import label8, squared_distance
from simulator.settings import CELL_M

Origin = Literal["generated", "imported"]


@dataclass(frozen=True)
class RoomGeometry:
    """What a disk of squared radius ``radius2`` (cells) can reach in a room."""

    radius2: int
    dist2: npt.NDArray[np.int32]
    """Squared distance (cells) from each cell centre to the nearest obstacle cell centre."""
    region: npt.NDArray[np.bool_]
    """Cells where the robot's centre may be: the largest connected set of fitting poses."""
    floor: npt.NDArray[np.bool_]
    """Cells the disk can touch from the region: the denominator of coverage."""

    @cached_property
    def floor_cells(self) -> int:
        """Number of floor cells."""
        return int(self.floor.sum())

    @cached_property
    def start_cells(self) -> npt.NDArray[np.int64]:
        """Flat indices (row-major) of the region's cells, in increasing order."""
        return np.flatnonzero(self.region).astype(np.int64)

    @cached_property
    def fits_flat(self) -> npt.NDArray[np.uint8]:
        """1 where the centre may be (in the region), flat, for the kernel's single-lookup test."""
        return np.ascontiguousarray(self.region.ravel(), dtype=np.uint8)


def _squared_distance_to(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.int32]:
    """Squared distance from every cell centre to the nearest True cell (outside counts as True)."""
    return squared_distance(mask, outside=True).astype(np.int32)


def compute_geometry(free: npt.NDArray[np.bool_], radius2: int) -> RoomGeometry:
    """Derive the distance field, pose region and floor of a free mask for a disk of radius2."""
    dist2 = _squared_distance_to(~free)
    fits = dist2 > radius2
    labels, n = label8(fits)
    if n == 0:
        raise RoomError("room has no place where the robot fits: no pose region, no floor")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    region = labels == int(np.argmax(sizes))
    floor = squared_distance(region) <= radius2
    return RoomGeometry(radius2=radius2, dist2=dist2, region=region, floor=floor)


@dataclass(eq=False)
class Room:
    """A free/obstacle grid at ``cell_m`` metres per cell (True = free), with its provenance."""

    free: npt.NDArray[np.bool_]
    name: str = "room"
    origin: Origin = "generated"
    cell_m: float = CELL_M
    meta: dict[str, Any] = field(default_factory=dict)
    _geometry: dict[int, RoomGeometry] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        free = np.asarray(self.free)
        if free.ndim != 2 or min(free.shape) < 1:
            raise RoomError(f"room grid must be a non-empty 2-D array, got shape {free.shape}")
        self.free = np.ascontiguousarray(free, dtype=bool)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the grid."""
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) in metres."""
        return (self.shape[1] * self.cell_m, self.shape[0] * self.cell_m)

    def geometry(self, radius2: int) -> RoomGeometry:
        """The geometry for a disk of squared radius ``radius2`` cells, computed once and kept."""
        if radius2 not in self._geometry:
            self._geometry[radius2] = compute_geometry(self.free, radius2)
        return self._geometry[radius2]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Room):
            return NotImplemented
        return (
            self.shape == other.shape
            and bool(np.array_equal(self.free, other.free))
            and self.cell_m == other.cell_m
        )

    def __hash__(self) -> int:
        return hash((self.shape, self.free.tobytes()))

    # -- the room file (formats.room) ----------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The room file's bytes (``formats.room``: packed bits and a JSON header, compressed)."""
        doc = RoomDocument(self.free, self.name, self.origin, self.cell_m, self.meta)
        return encode_room(doc)

    @classmethod
    def from_bytes(cls, data: bytes, *, source: str = "room data") -> Room:
        """Inverse of :meth:`to_bytes`; refuses anything that is not a room of ours."""
        doc = decode_room(data, source=source)
        origin: Origin = "generated" if doc.origin == "generated" else "imported"
        return cls(free=doc.free, name=doc.name, origin=origin, cell_m=doc.cell_m, meta=doc.meta)

    def save(self, path: str | Path) -> Path:
        """Write the room to ``path`` (conventionally ``*.room``)."""
        p = Path(path)
        p.write_bytes(self.to_bytes())
        return p

    @classmethod
    def load(cls, path: str | Path) -> Room:
        """Read a room written by :meth:`save`."""
        data, source = read_document(path, "room", RoomError)
        return cls.from_bytes(data, source=source)
