"""Occupancy images (PNG, PGM) as free masks, and their resampling to room cells: one rule.

Free is white: a pixel is free when its gray value is at least ``FREE_MIN`` (250), so ROS maps'
254 free cells count and their 205 "unknown" do not; transparent pixels are obstacles. Resampling
is conservative: a target cell is free only when every source pixel it overlaps is free, so
one-pixel walls survive a downsampling. The simulator reads files with it, the server the maps
robots register (``decode_free_mask`` takes the bytes).
"""

from __future__ import annotations

import io
import math

import numpy as np
import numpy.typing as npt
from PIL import Image, UnidentifiedImageError

from formats.mapfeatures import (
    FEATURE_CELL_M,
    FEATURE_NAMES,
    ROBOT_RADIUS_M,
    MapError,
    MapTooLargeError,
    Vector,
    map_features,
)

Mask = npt.NDArray[np.bool_]
FREE_MIN = 250
MAX_PIXELS = 60_000_000


def decode_free_mask(data: bytes, max_pixels: int = MAX_PIXELS) -> Mask:
    """An occupancy image's bytes as a free mask (True where the pixel is white)."""
    if not data:
        raise MapError("empty map: no bytes")
    try:
        with Image.open(io.BytesIO(data)) as im:
            if im.width * im.height > max_pixels:
                raise MapTooLargeError(
                    f"map of {im.width}x{im.height} pixels is too big "
                    f"(limit {max_pixels:.3g} pixels)"
                )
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
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        if isinstance(exc, MapError):
            raise
        why = "" if isinstance(exc, UnidentifiedImageError) else f" ({exc})"  # no object reprs
        raise MapError(f"not a readable PNG/PGM image{why}") from exc
    if free.ndim != 2 or free.size == 0:
        raise MapError("image has no pixels")
    if not free.any():
        raise MapError("image has no free (white) pixel")
    return np.ascontiguousarray(free)


def _any_obstacle_along(obstacle: Mask, axis: int, ratio: float) -> Mask:
    """Resample one axis: a target cell is obstacle when any source pixel it overlaps is."""
    n_src = obstacle.shape[axis]
    n_dst = max(1, math.floor(n_src / ratio + 1e-9))
    edges = np.arange(n_dst + 1, dtype=np.float64) * ratio
    lo = np.floor(edges[:-1] + 1e-9).astype(np.int64)
    hi = np.minimum(np.ceil(edges[1:] - 1e-9).astype(np.int64), n_src)
    hi = np.maximum(hi, lo + 1)
    counts = np.cumsum(obstacle, axis=axis, dtype=np.int64)
    counts = np.concatenate([np.zeros_like(np.take(counts, [0], axis=axis)), counts], axis=axis)
    return np.asarray(np.take(counts, hi, axis=axis) - np.take(counts, lo, axis=axis) > 0)


def resample_free(free: Mask, src_m: float, dst_m: float, max_cells: float) -> Mask:
    """Resample a free mask from ``src_m`` to ``dst_m`` metres per cell (conservatively)."""
    if not (src_m > 0 and math.isfinite(src_m)):
        raise MapError(f"resolution must be a positive number of metres per cell, got {src_m}")
    if math.isclose(src_m, dst_m, rel_tol=1e-9):
        return free.copy()
    ratio = dst_m / src_m
    out_cells = (free.shape[0] / ratio) * (free.shape[1] / ratio)
    if out_cells > max_cells:
        raise MapTooLargeError(
            f"image at {src_m} m/cell would give {out_cells:.3g} cells at {dst_m} m/cell "
            f"(limit {max_cells:.3g}): check the resolution"
        )
    obstacle = _any_obstacle_along(~free, 0, ratio)
    obstacle = _any_obstacle_along(obstacle, 1, ratio)
    return ~obstacle


_POSE_SHARE = FEATURE_NAMES.index("pose_share")


def image_features(data: bytes, resolution_m: float, max_pixels: int = MAX_PIXELS) -> Vector:
    """The features of an occupancy image, refusing one with no floor a robot fits in.

    The image is resampled by the rule above straight onto the features' grid
    (``FEATURE_CELL_M``), which is what ``map_features`` does to a room's grid: a room image at
    the rooms' 2.54 cm gets the features of the room.
    """
    free = decode_free_mask(data, max_pixels)
    grid = resample_free(free, resolution_m, FEATURE_CELL_M, max_pixels)
    if not grid.any():
        raise MapError(
            f"no free floor a robot fits in: at {resolution_m} m/pixel no free pixel is "
            f"{FEATURE_CELL_M} m wide"
        )
    features = map_features(grid, FEATURE_CELL_M)
    if features[_POSE_SHARE] <= 0:
        raise MapError(f"no free floor a robot fits in (radius {ROBOT_RADIUS_M} m)")
    return features
