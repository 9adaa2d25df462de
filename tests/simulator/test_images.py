"""Occupancy images: reading, conservative resampling, and every real map loading and running."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from formats import RoomError
from simulator.images import import_image, read_floorplan_index, read_free_mask, resample_free
from simulator.randmachine import random_machines
from simulator.run import simulate
from simulator.settings import CELL_M, SimSettings


def write_gray(path: Path, arr: np.ndarray) -> Path:
    Image.fromarray(arr.astype(np.uint8), mode="L").save(path)
    return path


def test_png_and_pgm_read_white_as_free(tmp_path: Path) -> None:
    arr = np.full((40, 60), 255, np.uint8)
    arr[:, :3] = 0
    arr[10:20, 10:20] = 205  # ROS "unknown" counts as obstacle
    arr[30, 30] = 254  # ROS free
    for name in ("m.png", "m.pgm"):
        free = read_free_mask(write_gray(tmp_path / name, arr))
        assert free.shape == (40, 60)
        assert not free[:, :3].any()
        assert not free[10:20, 10:20].any()
        assert free[30, 30]
        assert free[35, 50]


def test_transparent_pixels_are_obstacles(tmp_path: Path) -> None:
    rgba = np.full((10, 10, 4), 255, np.uint8)
    rgba[:5, :, 3] = 0
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "a.png")
    free = read_free_mask(tmp_path / "a.png")
    assert not free[:5].any()
    assert free[5:].all()


def test_downsampling_keeps_one_pixel_walls() -> None:
    free = np.ones((500, 500), bool)
    free[:, 251] = False  # a wall one centimetre thick
    out = resample_free(free, 0.01, CELL_M)
    assert out.shape == (196, 196)
    assert (~out).any(axis=1).all()  # the wall still crosses every row
    assert out.mean() > 0.98


def test_upsampling_keeps_scale() -> None:
    free = np.ones((100, 200), bool)
    free[40:60, 80:120] = False  # 1 m x 2 m block at 5 cm
    out = resample_free(free, 0.05, CELL_M)
    assert out.shape == (196, 393)
    blocked = ~out
    h_m = blocked.any(axis=1).sum() * CELL_M
    w_m = blocked.any(axis=0).sum() * CELL_M
    assert h_m == pytest.approx(1.0, abs=2 * CELL_M)
    assert w_m == pytest.approx(2.0, abs=2 * CELL_M)


def test_same_resolution_is_unchanged() -> None:
    free = np.random.default_rng(0).random((50, 70)) > 0.3
    assert np.array_equal(resample_free(free, CELL_M, CELL_M), free)


def test_bad_images_are_refused_with_a_clear_message(tmp_path: Path) -> None:
    (tmp_path / "junk.png").write_bytes(b"\x89PNG not really")
    with pytest.raises(RoomError, match="not a readable PNG/PGM image"):
        read_free_mask(tmp_path / "junk.png")
    with pytest.raises(RoomError, match="no such image"):
        read_free_mask(tmp_path / "missing.png")
    (tmp_path / "map.jpg").write_bytes(b"")
    with pytest.raises(RoomError, match="unsupported image type"):
        read_free_mask(tmp_path / "map.jpg")
    with pytest.raises(RoomError, match="no free"):
        read_free_mask(write_gray(tmp_path / "black.png", np.zeros((20, 20))))
    with pytest.raises(RoomError, match="positive number of metres"):
        import_image(write_gray(tmp_path / "ok.png", np.full((20, 20), 255)), resolution=-1)
    with pytest.raises(RoomError, match="check the resolution"):
        import_image(tmp_path / "ok.png", resolution=100.0)
    tiny = write_gray(tmp_path / "tiny.png", np.pad(np.full((6, 6), 255), 1))
    with pytest.raises(RoomError, match="no place where the robot fits"):
        simulate(import_image(tiny), random_machines(1, 0)[0], 0)


@pytest.mark.slow
def test_every_real_map_loads_and_runs(floorplans_dir: Path) -> None:
    plans = read_floorplan_index(floorplans_dir)
    assert len(plans) == 124  # the redistributable maps shipped in data/floorplans
    m = random_machines(1, 5)[0]
    short = SimSettings(duration_s=5.0)
    for plan in plans:
        room = import_image(plan.path, plan.resolution_m or CELL_M)
        r = simulate(room, m, 0, short)
        assert r.floor_cells > 1000, plan.name
        assert 0 < r.coverage <= 1, plan.name
        if plan.resolution_m:
            with Image.open(plan.path) as im:
                size = (im.width * plan.resolution_m, im.height * plan.resolution_m)
            assert room.size_m == pytest.approx(size, abs=0.06), plan.name
