"""What a home's grid goes through after its layout: outlines cut by diagonal or curved walls,
and robot-vacuum scans (a partial, ragged map of what a robot saw).

Both take the home's free grid (True = free, an obstacle frame around it) and a random stream,
and return a new grid; ``simulator.homegen`` documents when each is applied.
"""

from __future__ import annotations

import numpy as np

from simulator.morphology import label8
from simulator.room import compute_geometry
from simulator.roomgen import RADIUS2, Mask, Rng
from simulator.settings import CELL_M

BLOCK = 4
"""Scans are drawn on blocks of 4 x 4 cells (about 10 cm), as a robot's map is coarse."""
STRAY_M2 = 0.5


def cut_outline(free: Mask, rng: Rng) -> Mask:
    """The grid with one corner of its outline cut off by a diagonal wall or a quarter circle."""
    rows, cols = np.flatnonzero(free.any(axis=1)), np.flatnonzero(free.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    h, w = r1 - r0, c1 - c0
    a, b = h * float(rng.uniform(0.3, 0.8)), w * float(rng.uniform(0.3, 0.8))
    rr, cc = np.ogrid[0:h, 0:w]
    y = rr if rng.random() < 0.5 else h - 1 - rr
    x = cc if rng.random() < 0.5 else w - 1 - cc
    if rng.random() < 0.5:  # a diagonal wall from (a, 0) to (0, b)
        out = y / a + x / b < 1.0
    else:  # a quarter circle centred on the far corner of the cut, radii a and b
        out = ((a - y) / a) ** 2 + ((b - x) / b) ** 2 > 1.0
        out &= (y < a) & (x < b)
    result = free.copy()
    result[r0:r1, c0:c1] &= ~out
    return result


def _blocks(free: Mask) -> Mask:
    """Free blocks of ``BLOCK`` x ``BLOCK`` cells (free when all their cells are)."""
    h, w = free.shape[0] // BLOCK, free.shape[1] // BLOCK
    return np.asarray(free[: h * BLOCK, : w * BLOCK].reshape(h, BLOCK, w, BLOCK).all(axis=(1, 3)))


def _cells(blocks: Mask, shape: tuple[int, int]) -> Mask:
    """Blocks back to cells, in a grid of ``shape`` (the rest obstacle)."""
    out = np.zeros(shape, dtype=bool)
    up = np.repeat(np.repeat(blocks, BLOCK, axis=0), BLOCK, axis=1)
    out[: up.shape[0], : up.shape[1]] = up
    return out


def _boundary(m: Mask) -> Mask:
    """Cells of ``m`` next to a cell outside it (4-neighbours)."""
    p = np.pad(m, 1)
    inner = p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
    return m & ~inner


def scan(free: Mask, rng: Rng, share: float) -> Mask:
    """What a robot vacuum saw of the home: discs of view around points of its floor until about
    ``share`` of the free floor is seen, the frontier and the walls frayed, specks of sensor
    noise and furniture legs inside, and a few stray fragments seen through gaps beyond."""
    g = _blocks(free)
    h, w = g.shape
    total = int(g.sum())
    seen = np.zeros_like(g)
    cells = np.argwhere(g)
    rr, cc = np.ogrid[0:h, 0:w]
    scale = CELL_M * BLOCK
    r, c = cells[int(rng.integers(len(cells)))]
    for _ in range(60):
        radius = float(rng.uniform(1.0, 3.5)) / scale
        seen |= (rr - r) ** 2 + (cc - c) ** 2 <= radius**2
        if (seen & g).sum() >= share * total:
            break
        edge = np.argwhere(_boundary(seen) & g)  # the next view from the edge of what was seen
        pick = edge if len(edge) else cells
        r, c = pick[int(rng.integers(len(pick)))]
    out = g & seen
    for _ in range(int(rng.integers(1, 4))):  # fray: boundary blocks lost at random
        b = _boundary(out)
        out &= ~(b & (rng.random(out.shape) < float(rng.uniform(0.2, 0.5))))
    specks = rng.random(out.shape) < float(rng.uniform(0.0, 0.02))
    out &= ~(specks & ~_boundary(out))
    stray = g & ~seen & (rng.random(g.shape) < 0.002)
    for r, c in np.argwhere(stray)[: int(rng.integers(0, 6))]:
        k = int(rng.integers(1, 6))
        out[r : r + k, c : c + int(rng.integers(1, 6))] = True
    out[0, :] = out[-1, :] = out[:, 0] = out[:, -1] = False
    return _cells(out, free.shape) & free


def reached(free: Mask) -> Mask:
    """A scan's floor the robot reaches, and stray fragments under ``STRAY_M2`` (up to a tenth)."""
    floor = compute_geometry(free, RADIUS2).floor & free
    labels, n = label8(free & ~floor)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = np.zeros(n + 1, dtype=bool)
    budget = 0.1 * floor.sum()  # the robot's floor stays at least 90% of the free cells
    for k in np.flatnonzero(sizes * CELL_M**2 < STRAY_M2):
        if k and sizes[k] <= budget:
            keep[k], budget = True, budget - sizes[k]
    return np.asarray(floor | keep[labels], dtype=bool)
