"""Occupancy images (PNG, PGM) in, rooms at 2.54 cm cells out.

Free is white: a pixel is free when its gray value is at least ``FREE_MIN`` (250), so ROS maps'
254 free cells count and their 205 "unknown" do not; transparent pixels are obstacles. Images are
resampled to the room cell size conservatively: a room cell is free only when every source pixel
it overlaps is free, so one-pixel walls survive a downsampling.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from PIL import Image, UnidentifiedImageError

from simulator.room import Room, RoomError
from simulator.settings import CELL_M

FREE_MIN = 250
IMAGE_SUFFIXES = (".png", ".pgm")
MAX_CELLS = 60_000_000


def read_free_mask(path: str | Path) -> npt.NDArray[np.bool_]:
    """Read an occupancy image: True where the pixel is free (white)."""
    p = Path(path)
    if p.suffix.lower() not in IMAGE_SUFFIXES:
        raise RoomError(f"{p}: unsupported image type {p.suffix!r}; use PNG or PGM")
    try:
        with Image.open(p) as im:
            im.load()
            if im.mode in ("RGBA", "LA", "PA") or "transparency" in im.info:
                rgba = np.asarray(im.convert("RGBA"))
                gray = np.asarray(im.convert("RGBA").convert("L"))
                free = (gray >= FREE_MIN) & (rgba[..., 3] == 255)
            elif im.mode in ("I", "I;16", "I;16B", "F"):
                arr = np.asarray(im, dtype=np.float64)
                top = float(arr.max()) if arr.size else 0.0
                free = arr >= top * FREE_MIN / 255 if top > 0 else np.zeros(arr.shape, bool)
            else:
                free = np.asarray(im.convert("L")) >= FREE_MIN
    except FileNotFoundError as exc:
        raise RoomError(f"{p}: no such image") from exc
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise RoomError(f"{p}: not a readable PNG/PGM image ({exc})") from exc
    if free.ndim != 2 or free.size == 0:
        raise RoomError(f"{p}: image has no pixels")
    if not free.any():
        raise RoomError(f"{p}: image has no free (white) pixel")
    return np.ascontiguousarray(free)


def _any_obstacle_along(
    obstacle: npt.NDArray[np.bool_], axis: int, ratio: float
) -> npt.NDArray[np.bool_]:
    """Resample one axis: a target cell is obstacle when any source pixel it overlaps is."""
    n_src = obstacle.shape[axis]
    n_dst = max(1, math.floor(n_src / ratio + 1e-9))
    edges = np.arange(n_dst + 1, dtype=np.float64) * ratio
    lo = np.floor(edges[:-1] + 1e-9).astype(np.int64)
    hi = np.minimum(np.ceil(edges[1:] - 1e-9).astype(np.int64), n_src)
    hi = np.maximum(hi, lo + 1)
    counts = np.cumsum(obstacle, axis=axis, dtype=np.int64)
    counts = np.concatenate([np.zeros_like(np.take(counts, [0], axis=axis)), counts], axis=axis)
    return np.take(counts, hi, axis=axis) - np.take(counts, lo, axis=axis) > 0


def resample_free(
    free: npt.NDArray[np.bool_], src_m: float, dst_m: float = CELL_M
) -> npt.NDArray[np.bool_]:
    """Resample a free mask from ``src_m`` to ``dst_m`` metres per cell (conservatively)."""
    if not (src_m > 0 and math.isfinite(src_m)):
        raise RoomError(f"resolution must be a positive number of metres per cell, got {src_m}")
    if math.isclose(src_m, dst_m, rel_tol=1e-9):
        return free.copy()
    ratio = dst_m / src_m
    out_cells = (free.shape[0] / ratio) * (free.shape[1] / ratio)
    if out_cells > MAX_CELLS:
        raise RoomError(
            f"image at {src_m} m/cell would give {out_cells:.3g} cells at {dst_m} m/cell "
            f"(limit {MAX_CELLS:.3g}): check the resolution"
        )
    obstacle = ~free
    obstacle = _any_obstacle_along(obstacle, 0, ratio)
    obstacle = _any_obstacle_along(obstacle, 1, ratio)
    return ~obstacle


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
