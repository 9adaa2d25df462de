"""Pictures of runs from above: floor, obstacles, covered cells, the path red -> blue in time.

A run is one raster of palette indices (``run_indices``, numpy only): the room's cells sampled
onto the map's pixels, the path drawn on them pixel by pixel in time order. ``run_png`` and
``render_run`` frame it with Pillow (a box, ticks in metres, the axis names and a title, text
in matplotlib's DejaVu Sans) and write a palette PNG: a few tens of milliseconds a picture,
where a matplotlib figure with a ``LineCollection`` of every tick and its constrained layout
cost half a second, which made the pictures half of a paper-scale build. ``draw_run`` puts the
same raster on a matplotlib ``Axes``, for figures of several runs.
"""

from __future__ import annotations

import io
import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from simulator.room import Room
from simulator.run import RunResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes

Indices = npt.NDArray[np.uint8]

BACKGROUND = ((0x2B, 0x2B, 0x2B), (0xB9, 0xB9, 0xB9), (0xF4, 0xF4, 0xF4), (0xA9, 0xCD, 0xEE))
"""Colours of 0 obstacle, 1 free but unreachable, 2 floor, 3 covered floor."""
PATH_COLOURS = "rainbow_r"
"""The path's colour map over time (matplotlib's): red at the start, violet at the end."""
PATH_LEVELS = 128
"""Shades of the path's colour map in the palette."""
PATH0 = len(BACKGROUND)
"""Palette index of the path's first shade."""
GREY0 = PATH0 + PATH_LEVELS
"""Palette index of black in the grey ramp of the frame and its text (64 shades to white)."""
GREY_LEVELS = 64
MARGINS_PT = (42.0, 10.0, 20.0, 30.0)
"""Left, right, top and bottom margins around the map, points (ticks, labels, title)."""


@lru_cache(maxsize=1)
def palette() -> npt.NDArray[np.uint8]:
    """The pictures' palette, ``(GREY0 + GREY_LEVELS, 3)``: backgrounds, path shades, greys."""
    from matplotlib import colormaps  # the colour map only: no figure is made

    path = np.asarray(colormaps[PATH_COLOURS](np.linspace(0, 1, PATH_LEVELS), bytes=True))[:, :3]
    grey = np.repeat(np.linspace(0, 255, GREY_LEVELS).round()[:, None], 3, axis=1)
    return np.vstack([np.array(BACKGROUND), path, grey]).astype(np.uint8)


def path_pixels(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.float64], width_px: int, height_px: int
) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """The pixels (row, column) a polyline crosses, with the segment each belongs to.

    ``x`` and ``y`` are in pixels; each segment is sampled every half pixel or closer, in order,
    so a later segment lands on top of an earlier one; the last point is drawn too. Pixels
    outside the image are dropped.
    """
    dx, dy = np.diff(x), np.diff(y)
    steps = np.maximum(1, np.ceil(2.0 * np.hypot(dx, dy))).astype(np.intp)
    seg = np.repeat(np.arange(dx.size), steps)
    first = np.repeat(np.cumsum(steps) - steps, steps)
    frac = (np.arange(seg.size) - first) / np.repeat(steps, steps)
    xs = np.append(x[seg] + frac * dx[seg], x[-1])  # and the last point, on the last segment
    ys = np.append(y[seg] + frac * dy[seg], y[-1])
    seg = np.append(seg, dx.size - 1)
    cols, rows = np.floor(xs).astype(np.intp), np.floor(ys).astype(np.intp)
    inside = (cols >= 0) & (cols < width_px) & (rows >= 0) & (rows < height_px)
    return rows[inside], cols[inside], seg[inside]


def run_indices(
    room: Room, result: RunResult, radius2: int, width_px: int, height_px: int
) -> Indices:
    """A run as ``height_px`` x ``width_px`` indices into ``palette()``: the room's cells
    (nearest cell), the path over them shaded by time (one pixel wide)."""
    g = room.geometry(radius2)
    cls = np.where(room.free, 1, 0).astype(np.uint8)
    cls[g.floor] = 2
    if result.covered is not None:
        cls[result.covered & g.floor] = 3
    rows, cols = room.shape
    ri = np.minimum(((np.arange(height_px) + 0.5) * rows / height_px).astype(np.intp), rows - 1)
    ci = np.minimum(((np.arange(width_px) + 0.5) * cols / width_px).astype(np.intp), cols - 1)
    img: Indices = cls[np.ix_(ri, ci)]
    trj = result.trajectory
    if trj is not None and trj.t.size > 1:
        r, c, seg = path_pixels(trj.x * (width_px / cols), trj.y * (height_px / rows),
                                width_px, height_px)  # fmt: skip
        t = trj.t[:-1]
        span = float(t[-1] - t[0]) or 1.0
        shade = np.minimum(((t - t[0]) / span * PATH_LEVELS).astype(np.intp), PATH_LEVELS - 1)
        img[r, c] = (PATH0 + shade[seg]).astype(np.uint8)
    return img


def run_raster(
    room: Room, result: RunResult, radius2: int, width_px: int, height_px: int
) -> npt.NDArray[np.uint8]:
    """The run as an RGB image, ``(height_px, width_px, 3)``: ``run_indices`` in colour."""
    return palette()[run_indices(room, result, radius2, width_px, height_px)]


@lru_cache(maxsize=8)
def _font(size_px: int) -> ImageFont.FreeTypeFont:
    import matplotlib  # its data folder only: DejaVu Sans, the font of the project's figures

    path = os.path.join(matplotlib.get_data_path(), "fonts", "ttf", "DejaVuSans.ttf")
    return ImageFont.truetype(path, size_px)


def ticks(length_m: float, most: int = 8) -> list[float]:
    """Tick positions from 0 to ``length_m`` at a step of 1, 2, 2.5 or 5 times a power of ten."""
    if length_m <= 0:
        return [0.0]
    raw = length_m / most
    power = 10.0 ** np.floor(np.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * power >= raw)
    return [float(v) for v in np.arange(0.0, length_m + step * 1e-9, step).round(9)]


def _margins_px(dpi: float) -> tuple[int, int, int, int]:
    """``MARGINS_PT`` in pixels at ``dpi``: left, right, top, bottom."""
    left, right, top, bottom = (round(v * dpi / 72.0) for v in MARGINS_PT)
    return left, right, top, bottom


def frame(indices: Indices, size_m: tuple[float, float], title: str, dpi: float) -> Image.Image:
    """The map's raster in a box with ticks in metres, the axis names and a title above."""
    pt = dpi / 72.0
    left, right, top, bottom = _margins_px(dpi)
    mh, mw = indices.shape
    width, height = left + mw + right, top + mh + bottom
    text = Image.new("L", (width, height), 255)
    draw = ImageDraw.Draw(text)
    small, label = _font(round(9 * pt)), _font(round(10 * pt))
    draw.rectangle((left - 1, top - 1, left + mw, top + mh), outline=0)
    tick = round(3.5 * pt)
    w_m, h_m = size_m
    for v in ticks(w_m):
        x = left + round(v / w_m * mw)
        draw.line((x, top + mh, x, top + mh + tick), fill=0)
        draw.text((x, top + mh + tick + 1), f"{v:g}", fill=0, font=small, anchor="mt")
    for v in ticks(h_m):
        y = top + round(v / h_m * mh)
        draw.line((left - 1 - tick, y, left - 1, y), fill=0)
        draw.text((left - tick - 3, y), f"{v:g}", fill=0, font=small, anchor="rm")
    draw.text((left + mw // 2, height - 2), "x (m)", fill=0, font=small, anchor="md")
    ylabel = Image.new("L", (round(small.getlength("y (m)")) + 2, round(small.size) + 4), 255)
    ImageDraw.Draw(ylabel).text((1, 1), "y (m)", fill=0, font=small)
    ylabel = ylabel.rotate(90, expand=True, fillcolor=255)
    text.paste(ylabel, (2, top + (mh - ylabel.height) // 2))
    size = round(10 * pt)  # the title over the map, smaller (then cut) where it would not fit
    while size > 6 and label.getlength(title) > width - 8:
        size -= 1
        label = _font(size)
    while len(title) > 1 and label.getlength(title) > width - 8:
        title = title[:-2] + "\u2026"
    half = round(label.getlength(title) / 2)
    x = min(max(left + mw // 2, half + 4), width - 4 - half)
    draw.text((x, top - round(4 * pt)), title, fill=0, font=label, anchor="md")
    grey = GREY0 + (np.asarray(text, np.uint16) * (GREY_LEVELS - 1) + 127) // 255
    out = grey.astype(np.uint8)
    out[top : top + mh, left : left + mw] = indices
    img = Image.fromarray(out, mode="P")
    img.putpalette(palette().tobytes())
    return img


def _picture(
    room: Room, result: RunResult, radius2: int, title: str | None, width_in: float, dpi: float
) -> Image.Image:
    left, right, top, _ = _margins_px(dpi)
    w_m, h_m = room.size_m
    mw = max(1, round(width_in * dpi) - left - right)
    mh = max(1, round(mw * h_m / w_m)) if w_m else mw
    indices = run_indices(room, result, radius2, mw, mh)
    trj = result.trajectory
    pic = frame(indices, room.size_m, title or f"coverage {result.coverage:.3f}", dpi)
    if trj is not None and trj.t.size > 1:  # the start, a red dot
        x = left + trj.x[0] * mw / room.shape[1]
        y = top + trj.y[0] * mh / room.shape[0]
        r = 2.5 * dpi / 72.0
        ImageDraw.Draw(pic).ellipse((x - r, y - r, x + r, y + r), fill=PATH0)
    return pic


def run_png(
    room: Room, result: RunResult, radius2: int, title: str | None = None, width_in: float = 4.8
) -> bytes:
    """A picture of one run as PNG bytes (80 dpi)."""
    buf = io.BytesIO()
    _picture(room, result, radius2, title, width_in, 80).save(buf, format="PNG")
    return buf.getvalue()


def render_run(
    room: Room, result: RunResult, radius2: int, path: str | Path, title: str | None = None
) -> Path:
    """Write a picture of one run to ``path`` (PNG, 7 inches at 120 dpi)."""
    out = Path(path)
    _picture(room, result, radius2, title, 7.0, 120).save(out, format="PNG")
    return out


def draw_run(
    ax: Axes, room: Room, result: RunResult, radius2: int, title: str | None = None
) -> None:
    """Draw one run on a matplotlib ``ax``, for figures of several runs (the raster is made at
    the axes' size in pixels, so place the axes first)."""
    w, h = room.size_m
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_aspect("equal")
    ax.apply_aspect()
    box = ax.get_window_extent()  # pixels
    width_px, height_px = max(1, round(box.width)), max(1, round(box.height))
    ax.imshow(run_raster(room, result, radius2, width_px, height_px), extent=(0, w, h, 0),
              interpolation="nearest")  # fmt: skip
    trj = result.trajectory
    if trj is not None and trj.t.size > 1:
        ax.plot(trj.x[0] * room.cell_m, trj.y[0] * room.cell_m, "o", color="red", markersize=5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"coverage {result.coverage:.3f}", fontsize=9)
