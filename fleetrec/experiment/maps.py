"""Maps in feature space: the features of real and generated maps, and the coverage check.

The check asks how much of a set of real maps the database's rooms cover: the share of real maps
whose nearest database map (``formats.mapfeatures.NeighbourScale``, standardised on the
database) is farther than 95% of the database maps' own nearest-neighbour distances. It needs
only grids and features, no simulation.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from formats import FEATURE_NAMES, NeighbourScale, map_features
from simulator import folder_rooms, generate_home, generate_room, load_room

Matrix = npt.NDArray[np.float64]


def folder_features(folder: str | Path) -> tuple[list[str], Matrix]:
    """The names and features (rows) of a folder's maps."""
    names, rows = [], []
    for ref in folder_rooms(folder):
        room = load_room(ref.path, ref.resolution_m)
        names.append(ref.name)
        rows.append(map_features(room.free, room.cell_m))
    return names, np.asarray(rows)


def generated_features(seed: int, rooms: int, homes: int) -> tuple[Matrix, Matrix]:
    """Features of rooms ``0..rooms-1`` and homes ``0..homes-1`` of ``seed``."""
    r = [map_features((g := generate_room(seed, i)).free, g.cell_m) for i in range(rooms)]
    h = [map_features((g := generate_home(seed, i)).free, g.cell_m) for i in range(homes)]
    empty = np.zeros((0, len(FEATURE_NAMES)))
    return (np.asarray(r) if r else empty), (np.asarray(h) if h else empty)


def beyond_share(database: Matrix, real: Matrix, quantile: float = 95.0) -> dict[str, Any]:
    """Share of ``real`` maps beyond the database's ``quantile`` nearest-neighbour distance."""
    scale = NeighbourScale.fit(database, quantile)
    d = scale.nearest(real)
    return {
        "database_maps": int(database.shape[0]),
        "radius": round(scale.radius, 4),
        "beyond": int((d > scale.radius).sum()),
        "share_beyond": round(float((d > scale.radius).mean()), 4),
        "median_distance": round(float(np.median(d)), 4),
    }


def coverage_check(
    floorplans: str | Path, *, seed: int, rooms: int, homes: int, quantile: float = 95.0
) -> dict[str, Any]:
    """The check before (rooms only) and after (rooms and homes), with what it took."""
    t0 = time.perf_counter()
    names, real = folder_features(floorplans)
    t1 = time.perf_counter()
    fr, fh = generated_features(seed, rooms, homes)
    t2 = time.perf_counter()
    before = beyond_share(fr, real, quantile)
    after = beyond_share(np.vstack([fr, fh]), real, quantile)
    med = {n: [round(float(np.median(x[:, i])), 4) if len(x) else None for x in (real, fr, fh)]
           for i, n in enumerate(FEATURE_NAMES)}  # fmt: skip
    return {
        "real_maps": len(names), "seed": seed, "rooms": rooms, "homes": homes,
        "quantile": quantile, "before": before, "after": after,
        "medians_real_rooms_homes": med,
        "seconds": {"real_features": round(t1 - t0, 1), "generated": round(t2 - t1, 1)},
    }  # fmt: skip
