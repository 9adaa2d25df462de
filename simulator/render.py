"""Pictures of runs from above: floor, obstacles, covered cells, the path red -> blue in time.

Drawn with matplotlib's object API (``Figure``): no pyplot state, no backend chosen.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from simulator.room import Room
from simulator.run import RunResult

_BACKGROUND = ListedColormap(["#2b2b2b", "#b9b9b9", "#f4f4f4", "#a9cdee"])
"""0 obstacle, 1 free but unreachable, 2 floor, 3 covered floor."""


def draw_run(
    ax: Axes, room: Room, result: RunResult, radius2: int, title: str | None = None
) -> None:
    """Draw one run on ``ax`` (needs a result with its trajectory and covered grid)."""
    g = room.geometry(radius2)
    img = np.where(room.free, 1, 0)
    img[g.floor] = 2
    if result.covered is not None:
        img[result.covered & g.floor] = 3
    w, h = room.size_m
    ax.imshow(img, cmap=_BACKGROUND, vmin=0, vmax=3, extent=(0, w, h, 0), interpolation="nearest")
    trj = result.trajectory
    if trj is not None and trj.t.size > 1:
        pts = np.column_stack([trj.x, trj.y]) * room.cell_m
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        lc = LineCollection(list(segs), cmap="rainbow_r", linewidths=0.9)
        lc.set_array(trj.t[:-1])
        ax.add_collection(lc)
        ax.plot(*pts[0], marker="o", color="red", markersize=5)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"coverage {result.coverage:.3f}", fontsize=9)


def _figure(
    room: Room, width_in: float, min_height_in: float, extra_in: float, **kw: Any
) -> Figure:
    """A figure ``width_in`` wide whose height follows the room's aspect."""
    w, h = room.size_m
    aspect = h / w if w else 1.0
    return Figure(figsize=(width_in, max(min_height_in, width_in * aspect) + extra_in), **kw)


def run_png(
    room: Room, result: RunResult, radius2: int, title: str | None = None, width_in: float = 4.8
) -> bytes:
    """A picture of one run as PNG bytes."""
    fig = _figure(room, width_in, 2.0, 0.5, layout="constrained")
    draw_run(fig.add_subplot(), room, result, radius2, title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, metadata={"Software": None})
    return buf.getvalue()


def render_run(
    room: Room, result: RunResult, radius2: int, path: str | Path, title: str | None = None
) -> Path:
    """Write a picture of one run to ``path`` (PNG)."""
    fig = _figure(room, 7.0, 2.5, 0.6, dpi=120)
    draw_run(fig.add_subplot(), room, result, radius2, title)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    return out
