"""Render a 3 x 4 grid of example generated rooms to docs/img/rooms.png (run from anywhere)."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simulator.room import Room  # noqa: E402
from simulator.roomgen import RADIUS2, generate_room  # noqa: E402

SEED = 0
ROWS, COLS = 3, 4
OUT = ROOT / "docs" / "img" / "rooms.png"


def example(index: int) -> Room:
    """Room ``index`` of SEED; the first panel is the 300 x 180-cell benchmark room instead."""
    if index == 0:
        return generate_room(SEED, 0, width_cells=300, height_cells=180, shape="rect")
    return generate_room(SEED, index)


def render(ax: Axes, room: Room, title: str) -> None:
    """Draw a room: obstacles dark, free floor the robot cannot reach grey, its floor tinted."""
    img = np.empty((*room.shape, 3))
    img[:] = (0.15, 0.15, 0.18)
    img[room.free] = (0.78, 0.78, 0.78)
    img[room.geometry(RADIUS2).floor] = (0.93, 0.96, 1.00)
    w, h = room.size_m
    ax.imshow(img, extent=(0, w, h, 0), interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def main() -> None:
    """Render the examples and save the picture."""
    fig, axes = plt.subplots(ROWS, COLS, figsize=(13, 10))
    for i, ax in enumerate(axes.ravel()):
        room = example(i)
        m, (w, h) = room.meta, room.size_m
        name = "benchmark, " if i == 0 else ""
        render(ax, room, f"{name}{w:.1f} x {h:.1f} m {m['shape']} {m['use']}, d={m['density']:.2f}")
    fig.suptitle(
        f"Generated rooms (seed {SEED}; axes in metres; pale blue: floor the 17.8 cm robot reaches,"
        " grey: free but out of its reach)"
    )
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=90)
    print(f"wrote {OUT} ({OUT.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
