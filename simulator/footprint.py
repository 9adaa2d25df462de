"""The robot's footprint on the grid: the disk's cell offsets and the cells each unit move adds."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import numpy.typing as npt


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
