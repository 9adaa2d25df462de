"""Cheap features of an occupancy grid, the same for the build and the server (numpy only).

A map is a boolean grid (True = free) at ``cell_m`` metres per cell, as a room is. Features are
computed on a coarser grid of about 5 cm (``FEATURE_CELL_M``: blocks of whole cells, a block free
only when all its cells are), so a 250 m^2 home costs tens of milliseconds. Distances are
measured by erosion (an octagonal metric, alternating 4- and 8-neighbour steps), in metres.

``FEATURE_NAMES`` lists them (35): floor size and shape (areas, bounding box, perimeter, the
isoperimetric ratio 4 pi A / P^2, corners), obstacles (islands: obstacle blobs that do not touch
the grid's edge; small ones are legs), free components, clearance percentiles, the share of free
cells near walls, what a robot of radius 0.178 m reaches (poses, reachable floor, narrow
passages), rooms (blobs of clearance 0.45 m or more, which doorways separate) and free path
lengths along rows and columns.

``NeighbourScale`` is the rule for "outside the database's range": features (counts, areas,
lengths and densities through log1p, ``LOG_FEATURES``) standardised by the database's mean and
deviation, clipped to +-``Z_CLIP``; a map lies beyond the range when its nearest database map is
farther than the ``quantile`` of the database maps' own nearest-neighbour distances.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from formats.errors import UserError

Mask = npt.NDArray[np.bool_]
Vector = npt.NDArray[np.float64]

FEATURE_CELL_M = 0.0508
ROBOT_RADIUS_M = 0.178
ROOM_CLEARANCE_M = 0.45
MAX_CLEARANCE_M = 4.0
Z_CLIP = 4.0
"""Standardised features are clipped to +-4: a feature the database hardly varies in (the share
of free floor in one piece) cannot alone put a map out of range."""
FEATURE_NAMES = (
    "free_area_m2", "log_free_area", "bbox_area_m2", "bbox_aspect", "bbox_fill",
    "perimeter_m", "isoperimetric", "perimeter_per_m2", "corners_per_m2",
    "islands", "islands_per_m2", "small_island_share", "island_area_share",
    "free_components", "largest_free_share",
    "clear_p10", "clear_p25", "clear_p50", "clear_p75", "clear_p90", "clear_max",
    "near_wall_30", "near_wall_60",
    "pose_share", "pose_components", "largest_pose_share", "floor_share", "narrow_share",
    "rooms", "largest_room_share",
    "path_mean_m", "path_median_m", "path_p90_m", "path_anisotropy", "log_floor_area",
)  # fmt: skip
LOG_FEATURES = frozenset({
    "free_area_m2", "bbox_area_m2", "perimeter_m", "perimeter_per_m2", "corners_per_m2",
    "islands", "islands_per_m2", "free_components", "pose_components", "rooms",
    "path_mean_m", "path_median_m", "path_p90_m",
})  # fmt: skip
_LOG = np.asarray([n in LOG_FEATURES for n in FEATURE_NAMES])


class MapError(UserError):
    """A map that features cannot be computed for, with the reason."""


class MapTooLargeError(MapError):
    """A map beyond a size limit (its pixels, or its cells once resampled)."""


def coarsen(free: Mask, cell_m: float) -> tuple[Mask, float]:
    """The grid in blocks of about ``FEATURE_CELL_M`` (a block is free when all its cells are)."""
    k = max(1, round(FEATURE_CELL_M / cell_m))
    h, w = (free.shape[0] // k) * k, (free.shape[1] // k) * k
    if h == 0 or w == 0:
        return np.asarray(free, dtype=bool), cell_m
    blocks = np.asarray(free[:h, :w], dtype=bool).reshape(h // k, k, w // k, k)
    return np.asarray(blocks.all(axis=(1, 3)), dtype=bool), cell_m * k


def _erode(m: Mask, eight: bool) -> Mask:
    """One erosion step (outside the grid counts as obstacle)."""
    p = np.pad(m, 1)
    out = m & p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]
    if eight:
        out &= p[:-2, :-2] & p[:-2, 2:] & p[2:, :-2] & p[2:, 2:]
    return out


def clearance_steps(free: Mask, limit: int) -> npt.NDArray[np.int32]:
    """For each free cell, how many erosion steps it survives (1 = next to an obstacle)."""
    steps = np.zeros(free.shape, dtype=np.int32)
    m = free.copy()
    for k in range(limit):
        if not m.any():
            break
        steps += m
        m = _erode(m, eight=k % 2 == 1)
    return steps


def _dilate(m: Mask, n: int) -> Mask:
    """``n`` dilation steps (alternating 4- and 8-neighbour), the inverse of the erosion."""
    for k in range(n):
        m = ~_erode(~m, eight=k % 2 == 1)
    return m


def label(mask: Mask, eight: bool = False) -> tuple[npt.NDArray[np.int64], int]:
    """Connected components: labels 1..n (0 outside the mask) and n.

    Union-find on arrays: every round hooks the larger root of each edge's two ends under the
    smaller, then compresses the paths fully; a few rounds reach the fixed point.
    """
    h, w = mask.shape
    n = int(mask.sum())
    compact = np.full((h, w), -1, dtype=np.int64)
    compact[mask] = np.arange(n, dtype=np.int64)
    shifts = [(0, 1), (1, 0)] + ([(1, 1), (1, -1)] if eight else [])
    ends = []
    for dr, dc in shifts:
        ca, cb = (slice(0, w - dc), slice(dc, w)) if dc >= 0 else (slice(-dc, w), slice(0, w + dc))
        a, b = compact[: h - dr, ca], compact[dr:, cb]
        both = (a >= 0) & (b >= 0)
        ends.append((a[both], b[both]))
    ea, eb = np.concatenate([e[0] for e in ends]), np.concatenate([e[1] for e in ends])
    parent = np.arange(n, dtype=np.int64)
    while True:
        pa, pb = parent[ea], parent[eb]
        differ = pa != pb
        if not differ.any():
            break
        np.minimum.at(parent, np.maximum(pa, pb)[differ], np.minimum(pa, pb)[differ])
        while True:
            up = parent[parent]
            if np.array_equal(up, parent):
                break
            parent = up
        ea, eb = ea[differ], eb[differ]
    roots, out = np.unique(parent, return_inverse=True)
    result = np.zeros((h, w), dtype=np.int64)
    result[mask] = out + 1
    return result, int(roots.size)


def _sizes(lab: npt.NDArray[np.int64], n: int) -> npt.NDArray[np.int64]:
    return np.bincount(lab.ravel(), minlength=n + 1)[1:]


def _runs(free: Mask) -> npt.NDArray[np.int64]:
    """Lengths of the runs of free cells along each row."""
    p = np.pad(free, ((0, 0), (1, 1))).astype(np.int8)
    d = np.diff(p, axis=1)
    starts, ends = np.nonzero(d == 1), np.nonzero(d == -1)
    return np.asarray(ends[1] - starts[1], dtype=np.int64)


def map_features(free: Mask, cell_m: float) -> Vector:
    """The features of a map (``FEATURE_NAMES``, in that order)."""
    g, cm = coarsen(np.asarray(free, dtype=bool), cell_m)
    n_free = int(g.sum())
    if n_free == 0:
        raise MapError("map has no free cell")
    a = cm * cm
    area = n_free * a
    rows, cols = np.flatnonzero(g.any(axis=1)), np.flatnonzero(g.any(axis=0))
    bh, bw = (rows[-1] - rows[0] + 1) * cm, (cols[-1] - cols[0] + 1) * cm
    p = np.pad(g, 1)
    edges = int((p[1:] != p[:-1]).sum() + (p[:, 1:] != p[:, :-1]).sum())
    perimeter = edges * cm
    quad = p[1:, 1:].astype(np.int8) + p[:-1, 1:] + p[1:, :-1] + p[:-1, :-1]
    corners = int(((quad == 1) | (quad == 3)).sum())

    obst, n_obst = label(~g, eight=True)
    touching = np.unique(np.concatenate([obst[0], obst[-1], obst[:, 0], obst[:, -1]]))
    sizes = _sizes(obst, n_obst)
    island = np.ones(n_obst, dtype=bool)
    island[touching[touching > 0] - 1] = False
    isl_sizes = sizes[island] * a
    fl, n_fl = label(g)
    fsizes = _sizes(fl, n_fl)
    fsizes = fsizes[fsizes * a >= 0.05]

    steps = clearance_steps(g, int(MAX_CLEARANCE_M / cm))
    clear = (steps[g] - 0.5) * cm
    pose = steps * cm - 0.5 * cm >= ROBOT_RADIUS_M
    n_pose = int(pose.sum())
    if n_pose:
        pl, n_pl = label(pose, eight=True)
        psizes = _sizes(pl, n_pl)
        best = pl == int(np.argmax(psizes)) + 1
        floor = _dilate(best, round(ROBOT_RADIUS_M / cm)) & g
        narrow = float((pose & (steps * cm < 0.3)).sum()) / n_pose
        pcount, plargest = int((psizes * a >= 0.05).sum()), float(psizes.max()) / n_pose
    else:
        floor, narrow, pcount, plargest = np.zeros_like(g), 0.0, 0, 0.0
    roomy = steps * cm - 0.5 * cm >= ROOM_CLEARANCE_M
    rl, n_rl = label(roomy, eight=True) if roomy.any() else (roomy.astype(np.int64), 0)
    rsizes = _sizes(rl, n_rl)
    big_rooms = rsizes[rsizes * a >= 1.0]
    runs = np.concatenate([_runs(g), _runs(g.T)]) * cm
    hmean, vmean = float(_runs(g).mean()), float(_runs(g.T).mean())
    n_floor = int(floor.sum())
    values = [
        area, np.log(area), bh * bw, min(bh, bw) / max(bh, bw), area / (bh * bw),
        perimeter, 4 * np.pi * area / perimeter**2, perimeter / area, corners / area,
        float(island.sum()), float(island.sum()) / area,
        float((isl_sizes < 0.05).mean()) if isl_sizes.size else 0.0,
        float(isl_sizes.sum()) / (area + float(isl_sizes.sum())),
        float(fsizes.size), float(fsizes.max(initial=0)) / n_free,
        *np.percentile(clear, [10, 25, 50, 75, 90]), float(clear.max()),
        float((clear < 0.3).mean()), float((clear < 0.6).mean()),
        n_pose / n_free, float(pcount), plargest, n_floor / n_free, narrow,
        float(big_rooms.size), float(big_rooms.max(initial=0)) / max(int(roomy.sum()), 1),
        float(runs.mean()), float(np.median(runs)), float(np.percentile(runs, 90)),
        min(hmean, vmean) / max(hmean, vmean), np.log(max(n_floor * a, a)),
    ]  # fmt: skip
    return np.asarray(values, dtype=np.float64)


@dataclass(frozen=True)
class NeighbourScale:
    """A database of maps' features, standardised, and its range by nearest neighbours."""

    mean: Vector
    scale: Vector
    points: Vector
    radius: float
    """The ``quantile`` of the database maps' distances to their nearest other database map."""

    @classmethod
    def fit(cls, features: Vector, quantile: float = 95.0) -> NeighbourScale:
        """Standardise ``features`` (rows are maps) and measure their own spread."""
        x = _transform(features)
        if x.ndim != 2 or x.shape[0] < 2:
            raise MapError("a feature database needs at least two maps")
        mean, sd = x.mean(axis=0), x.std(axis=0)
        sd = np.where(sd > 1e-12, sd, 1.0)
        z = np.clip((x - mean) / sd, -Z_CLIP, Z_CLIP)
        d = _pairwise(z, z)
        np.fill_diagonal(d, np.inf)
        return cls(mean, sd, z, float(np.percentile(d.min(axis=1), quantile)))

    def standardise(self, features: Vector) -> Vector:
        """Features in the database's units (rows are maps)."""
        z = (_transform(features) - self.mean) / self.scale
        return np.asarray(np.clip(z, -Z_CLIP, Z_CLIP), dtype=np.float64)

    def nearest(self, features: Vector) -> Vector:
        """Each map's distance to its nearest database map."""
        return np.asarray(_pairwise(self.standardise(features), self.points).min(axis=1))

    def beyond(self, features: Vector) -> npt.NDArray[np.bool_]:
        """Which maps lie beyond the database's range."""
        return self.nearest(features) > self.radius


def features_json(features: Vector) -> str:
    """A map's features as stored (the ``rooms.features`` column): a JSON object by name."""
    values = np.asarray(features, dtype=np.float64)
    if values.shape != (len(FEATURE_NAMES),) or not np.isfinite(values).all():
        raise MapError(f"features must be {len(FEATURE_NAMES)} finite numbers")
    return json.dumps({n: float(v) for n, v in zip(FEATURE_NAMES, values, strict=True)})


def features_from_json(text: str | None) -> Vector | None:
    """The stored features, or None when absent or not of today's ``FEATURE_NAMES``."""
    if not text:
        return None
    try:
        doc = json.loads(text)
        values = [float(doc[n]) for n in FEATURE_NAMES]
    except (ValueError, TypeError, KeyError):
        return None
    return np.asarray(values, dtype=np.float64) if all(map(math.isfinite, values)) else None


def _transform(features: Vector) -> Vector:
    """Rows of features with the heavy-tailed ones through log1p."""
    x = np.atleast_2d(np.asarray(features, dtype=np.float64)).copy()
    if x.shape[-1] == len(FEATURE_NAMES):
        x[:, _LOG] = np.log1p(np.maximum(x[:, _LOG], 0.0))
    return x


def _pairwise(a: Vector, b: Vector) -> Vector:
    """Euclidean distances between the rows of ``a`` and of ``b``."""
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2 * a @ b.T
    return np.asarray(np.sqrt(np.maximum(d2, 0.0)), dtype=np.float64)
