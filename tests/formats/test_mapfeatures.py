"""Map features: exact values on drawn grids, the labelling and erosion helpers, the range rule."""

from __future__ import annotations

import numpy as np
import pytest

from formats.mapfeatures import (
    FEATURE_CELL_M,
    FEATURE_NAMES,
    MapError,
    NeighbourScale,
    clearance_steps,
    coarsen,
    label,
    map_features,
)

CELL = FEATURE_CELL_M  # one cell is one feature block: no coarsening in these tests


def _box(h: int, w: int) -> np.ndarray:
    """An h x w free rectangle inside a one-cell wall."""
    g = np.zeros((h + 2, w + 2), dtype=bool)
    g[1:-1, 1:-1] = True
    return g


def _f(free: np.ndarray, cell_m: float = CELL) -> dict[str, float]:
    return dict(zip(FEATURE_NAMES, map_features(free, cell_m).tolist(), strict=True))


def test_there_are_35_named_features() -> None:
    assert len(FEATURE_NAMES) == 35 == len(set(FEATURE_NAMES))
    assert map_features(_box(40, 60), CELL).shape == (35,)


def test_an_empty_room_measures_its_rectangle() -> None:
    f = _f(_box(40, 60))
    assert f["free_area_m2"] == pytest.approx(2400 * CELL**2)
    assert f["bbox_area_m2"] == pytest.approx(2400 * CELL**2)
    assert f["bbox_aspect"] == pytest.approx(40 / 60)
    assert f["bbox_fill"] == pytest.approx(1.0)
    assert f["perimeter_m"] == pytest.approx(200 * CELL)
    assert f["isoperimetric"] == pytest.approx(4 * np.pi * 2400 / 200**2)
    assert f["corners_per_m2"] == pytest.approx(4 / (2400 * CELL**2))
    assert f["islands"] == 0
    assert f["free_components"] == 1
    assert f["clear_max"] == pytest.approx(19.5 * CELL)  # the centre survives 20 erosions
    assert f["path_mean_m"] == pytest.approx((40 * 60 + 60 * 40) / 100 * CELL)
    assert f["rooms"] == 1
    assert f["pose_components"] == 1
    assert f["floor_share"] > 0.95


def test_furniture_counts_as_islands_and_a_wall_splits_rooms() -> None:
    g = _box(40, 100)
    g[10:14, 10:14] = False  # a box of 0.04 m^2
    g[30, 80] = False  # a leg
    f = _f(g)
    assert f["islands"] == 2
    assert f["small_island_share"] == pytest.approx(1.0)
    h = _box(40, 100)
    h[:, 50:52] = False  # a wall...
    f2 = _f(h)
    assert f2["free_components"] == 2
    assert f2["rooms"] == 2
    h[15:30, 50:52] = True  # ...with a doorway of 0.76 m
    f3 = _f(h)
    assert f3["free_components"] == 1
    assert f3["pose_components"] == 1
    assert f3["rooms"] == 2  # the doorway is narrower than a room's clearance
    assert f3["largest_pose_share"] == pytest.approx(1.0)


def test_coarsening_keeps_walls_and_features_do_not_depend_on_the_cell() -> None:
    fine = np.kron(_box(40, 60), np.ones((2, 2), dtype=bool))
    g, cm = coarsen(fine, CELL / 2)
    assert cm == pytest.approx(CELL)
    assert np.array_equal(g, _box(40, 60))
    assert np.allclose(map_features(fine, CELL / 2), map_features(_box(40, 60), CELL))
    wall = np.ones((8, 8), dtype=bool)
    wall[:, 3] = False
    assert not coarsen(wall, CELL / 2)[0][:, 1].any()


def test_label_matches_a_flood_fill() -> None:
    rng = np.random.default_rng(3)
    m = rng.random((30, 40)) < 0.55
    lab, n = label(m)
    seen = np.zeros_like(m)
    count = 0
    for start in zip(*np.nonzero(m), strict=True):
        if seen[start]:
            continue
        count += 1
        stack, ids = [start], set()
        seen[start] = True
        while stack:
            r, c = stack.pop()
            ids.add(int(lab[r, c]))
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < 30 and 0 <= cc < 40 and m[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    stack.append((rr, cc))
        assert len(ids) == 1
    assert n == count == len(np.unique(lab[m]))
    assert (lab[~m] == 0).all()


def test_clearance_counts_erosions() -> None:
    steps = clearance_steps(_box(5, 5), 10)
    assert steps[3, 3] == 3
    assert steps[1, 1] == 1
    assert steps[0, 0] == 0


def test_a_map_without_free_cells_is_refused() -> None:
    with pytest.raises(MapError, match="map has no free cell"):
        map_features(np.zeros((10, 10), dtype=bool), CELL)


def test_the_range_rule_flags_maps_far_from_the_database() -> None:
    rng = np.random.default_rng(0)
    db = rng.normal(size=(200, 5))
    scale = NeighbourScale.fit(db)
    own = scale.nearest(db)
    assert float(np.mean(own > scale.radius)) == 0.0  # a point is its own neighbour
    far = np.full((3, 5), 8.0)
    assert scale.beyond(far).tolist() == [True, True, True]
    assert not scale.beyond(db[:1] + 1e-6)[0]
    with pytest.raises(MapError, match="at least two maps"):
        NeighbourScale.fit(db[:1])
