"""Pictures of runs: the raster's pixels, the path in time order, the framed PNG."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from formats import stream
from simulator import SimSettings, generate_room, random_machine, render_run, run_png, simulate
from simulator.render import (
    GREY0,
    GREY_LEVELS,
    PATH0,
    PATH_LEVELS,
    palette,
    path_pixels,
    run_indices,
    run_raster,
    ticks,
)

SETTINGS = SimSettings(duration_s=60)


@pytest.fixture(scope="module")
def run():  # type: ignore[no-untyped-def]
    room = generate_room(0, 0)
    result = simulate(room, random_machine(stream(1, 2)), 3, SETTINGS, trajectory=True,
                      keep_covered=True)  # fmt: skip
    return room, result


def test_path_pixels_follow_the_segments_in_order_and_drop_what_is_outside() -> None:
    x = np.array([0.5, 5.5, 5.5, 12.0])
    y = np.array([0.5, 0.5, 3.5, 3.5])
    rows, cols, seg = path_pixels(x, y, 8, 6)
    first = seg == 0
    assert set(zip(rows[first], cols[first], strict=True)) == {(0, c) for c in range(6)}
    assert set(zip(rows[seg == 1], cols[seg == 1], strict=True)) == {(r, 5) for r in range(4)}
    assert np.all(np.diff(seg) >= 0)  # in time order: a later segment is drawn over
    assert cols.max() == 7
    assert cols.min() == 0


def test_indices_are_the_cells_and_the_path_shaded_by_time(run) -> None:  # type: ignore[no-untyped-def]
    room, result = run
    rows, cols = room.shape
    img = run_indices(room, result, SETTINGS.radius2_cells, cols, rows)  # one pixel per cell
    assert img.shape == (rows, cols)
    path = img >= PATH0
    g = room.geometry(SETTINGS.radius2_cells)
    assert np.all(img[~room.free] == 0)
    under = ~path & room.free
    assert np.array_equal(img[under] == 3, (result.covered & g.floor)[under])
    trj = result.trajectory
    r0, c0 = int(trj.y[0]), int(trj.x[0])
    r1, c1 = int(trj.y[-1]), int(trj.x[-1])
    assert img[r0, c0] < PATH0 + 8  # red, the start (unless the path crosses it later)
    assert img[r1, c1] >= PATH0 + PATH_LEVELS - 8  # violet, the end
    rgb = run_raster(room, result, SETTINGS.radius2_cells, cols, rows)
    assert np.array_equal(rgb, palette()[img])


def test_ticks_are_round_steps_from_zero() -> None:
    assert ticks(3.3) == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
    assert ticks(20.0) == [0.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0]
    assert ticks(0.0) == [0.0]


def test_png_is_a_palette_picture_of_the_map_with_its_frame_and_title(run, tmp_path) -> None:  # type: ignore[no-untyped-def]
    room, result = run
    png = run_png(room, result, SETTINGS.radius2_cells, "machine 3")
    img = Image.open(io.BytesIO(png))
    assert img.format == "PNG"
    assert img.mode == "P"
    assert img.width == 384
    a = np.asarray(img)
    title_band = a[: round(20 * 80 / 72) - 2]
    assert np.any(title_band < GREY0 + 32)  # dark text above the map
    assert a[:, :10].min() >= GREY0  # the left margin holds only greys (text, frame)
    w_m, h_m = room.size_m
    left, top = round(42 * 80 / 72), round(20 * 80 / 72)
    mw = 384 - left - round(10 * 80 / 72)
    assert img.height == top + round(mw * h_m / w_m) + round(30 * 80 / 72)
    assert np.any(a[top:, left:] >= PATH0)  # the path is drawn
    out = render_run(room, result, SETTINGS.radius2_cells, tmp_path / "run.png", "t")
    with Image.open(out) as big:
        assert big.width == 840


def test_draw_run_fills_the_axes_at_their_size_in_pixels(run) -> None:  # type: ignore[no-untyped-def]
    from matplotlib.figure import Figure

    from simulator.render import draw_run

    room, result = run
    fig = Figure(figsize=(4, 3), dpi=100)
    ax = fig.add_subplot()
    draw_run(ax, room, result, SETTINGS.radius2_cells, "t")
    (image,) = ax.get_images()
    h, w = np.asarray(image.get_array()).shape[:2]
    box = ax.get_position()
    assert abs(w - box.width * 400) <= 1
    assert abs(h - box.height * 300) <= 1
    assert ax.get_title() == "t"


def test_a_long_title_stays_inside_the_picture(run) -> None:  # type: ignore[no-untyped-def]
    room, result = run
    title = "a title much longer than the picture is wide, " * 3
    a = np.asarray(Image.open(io.BytesIO(run_png(room, result, SETTINGS.radius2_cells, title))))
    band = a[: round(20 * 80 / 72) - 2]
    ink = band < GREY0 + GREY_LEVELS - 1  # anything but white
    assert ink.sum() > 100  # the title is drawn
    assert not ink[:, :2].any()  # and none of it is cut at the picture's edges
    assert not ink[:, -2:].any()
