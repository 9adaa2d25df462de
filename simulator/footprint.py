"""The robot on the grid: the disk's cell offsets, the cells each unit move adds, and the room as
the kernel reads it (where the centre may be, and where no bump probe can fire)."""

from __future__ import annotations

import math
import weakref
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from simulator.room import RoomGeometry


@lru_cache(maxsize=64)
def disk_cells(radius2: int) -> tuple[tuple[int, int], ...]:
    """(dy, dx) of every cell whose centre lies within the disk: dy^2 + dx^2 <= radius2."""
    r = int(np.floor(np.sqrt(radius2)))
    return tuple(
        (dy, dx)
        for dy in range(-r, r + 1)
        for dx in range(-r, r + 1)
        if dy * dy + dx * dx <= radius2
    )


@lru_cache(maxsize=64)
def footprint_offsets(
    radius2: int, width: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Flat offsets for a grid ``width`` wide: (disk, edge_ptr, edge).

    ``edge[edge_ptr[k]:edge_ptr[k+1]]`` holds the offsets, from the new centre, of the cells that
    the disk gains on the unit move k = (dy + 1) * 3 + (dx + 1) of its centre cell.
    """
    cells = disk_cells(radius2)
    disk_set = set(cells)
    disk = np.array([dy * width + dx for dy, dx in cells], np.int64)
    ptr = [0]
    edge: list[int] = []
    for my in (-1, 0, 1):
        for mx in (-1, 0, 1):
            if my or mx:
                gained = [(dy, dx) for dy, dx in cells if (dy + my, dx + mx) not in disk_set]
                edge.extend(dy * width + dx for dy, dx in gained)
            ptr.append(len(edge))
    e = np.array(edge, np.int64)
    p = np.array(ptr, np.int64)
    for arr in (disk, e, p):  # cached and shared: nobody may write to them
        arr.setflags(write=False)
    return disk, p, e


def probe_reach(probe_dist: float) -> tuple[tuple[int, int], ...]:
    """(dy, dx) of every cell a bump probe at ``probe_dist`` cells can land in, from a centre
    anywhere in cell (0, 0) and at any heading (a superset: the probe's disk, with a margin)."""
    d = probe_dist + 1e-6  # rounding in x + d cos(a) stays far inside the margin
    k = math.floor(d) + 1

    def gap(i: int) -> int:  # the least |offset| along an axis from [0, 1) into [i, i + 1)
        return max(0, abs(i) - 1)

    return tuple(
        (dy, dx)
        for dy in range(-k, k + 1)
        for dx in range(-k, k + 1)
        if gap(dy) ** 2 + gap(dx) ** 2 <= d * d
    )


def quiet_cells(region: npt.NDArray[np.bool_], probe_dist: float) -> npt.NDArray[np.bool_]:
    """True where every cell a probe can land in (``probe_reach``) is in ``region``: from a centre
    there, no bump fires. Outside the grid counts as outside the region."""
    reach = probe_reach(probe_dist)
    k = max(max(abs(dy), abs(dx)) for dy, dx in reach)
    half = {dy: max(dx for ddy, dx in reach if ddy == dy) for dy, _ in reach}  # spans are rows
    rows, cols = region.shape
    bad = np.ones((rows + 2 * k, cols + 2 * k + 1), np.int32)
    bad[k : k + rows, k + 1 : k + 1 + cols] = ~region
    bad[:, 0] = 0
    acc = np.cumsum(bad, axis=1)  # acc[i, j + a] - acc[i, j - a - 1]: the bad of j-a..j+a
    total = np.zeros((rows, cols), np.int32)
    for dy, a in half.items():
        r = slice(k + dy, k + dy + rows)
        total += acc[r, k + a + 1 : k + a + 1 + cols] - acc[r, k - a : k - a + cols]
    quiet: npt.NDArray[np.bool_] = total == 0
    return quiet


_GRIDS: dict[tuple[int, float], tuple[weakref.ref[RoomGeometry], npt.NDArray[np.uint8]]] = {}


def kernel_grid(geometry: RoomGeometry, probe_dist: float) -> npt.NDArray[np.uint8]:
    """The room as the kernel reads it, flat: bit 0 where the centre may be (the pose region),
    bit 1 where no probe of a centre in that cell can leave it (``quiet_cells``). Kept while the
    geometry lives."""
    key = (id(geometry), probe_dist)
    hit = _GRIDS.get(key)
    if hit is not None and hit[0]() is geometry:
        return hit[1]
    quiet = quiet_cells(geometry.region, probe_dist).ravel()
    grid: npt.NDArray[np.uint8] = geometry.fits_flat | (quiet.astype(np.uint8) << np.uint8(1))
    grid.setflags(write=False)

    def forget(_: weakref.ref[RoomGeometry]) -> None:
        _GRIDS.pop(key, None)

    _GRIDS[key] = (weakref.ref(geometry, forget), grid)
    return grid
