"""Charts of the console, drawn on the server with matplotlib's object API (no pyplot state).

Each chart is a PNG named by an ETag built from what it shows (a room's trial count and last
trial, the matrix's size...): a browser that has it gets a 304, and a process keeps the last
few it drew. A process draws one chart at a time (``DRAWING``), on its chart thread, never on
the event loop: a page of charts queues behind itself, not in front of the robots' requests, and a
request waits for its chart ``WAIT_S`` at most. Machines' pictures and state diagrams are not drawn
here on request: they are stored (``server/ui/diagrams.py``).
"""

from __future__ import annotations

import io
import json
import threading
from collections.abc import Callable, Sequence
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from fastapi import Request
from fastapi.responses import Response

from server.deps import AppState
from server.ui.slow import Lane

if TYPE_CHECKING:
    from matplotlib.figure import Figure

CACHE_SIZE = 256
DRAWING = threading.Lock()
"""Held while this process draws a chart: one at a time (matplotlib holds the GIL most of it)."""
_PALETTE = (
    "#4e79a7",
    "#f28e2b",
    "#e15759",
    "#76b7b2",
    "#59a14f",
    "#edc948",
    "#b07aa1",
    "#ff9da7",
    "#9c755f",
    "#bab0ac",
    "#1f77b4",
    "#2ca02c",
    "#d62728",
    "#9467bd",
)


def machine_colour(machine_id: int) -> str:
    """A machine's colour, the same on every chart."""
    return _PALETTE[machine_id % len(_PALETTE)]


def _figure(width: float, height: float, *, constrained: bool = True) -> Figure:
    """A new figure of ``width`` x ``height`` inches: matplotlib is imported by the first chart
    drawn, not by every server process at start-up."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained" if constrained else None)


def png(fig: Figure) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    return buf.getvalue()


def chart_response(
    request: Request, state: AppState, etag: str, draw: Callable[[], bytes]
) -> Response:
    """The chart named ``etag``: 304 if the browser has it, else from the cache, or drawn by the
    process's chart thread; if that takes more than ``WAIT_S`` (a first heatmap at the paper's
    size on a busy machine), a placeholder now (not cached) and the chart at the next request."""
    tag = f'"{etag}"'

    def body() -> bytes | None:
        kept = state.charts.get(tag)
        if kept is not None:
            return kept
        return _CHARTS.within(state, tag, lambda: _drawn(state, tag, draw), WAIT_S)

    return _png(request, etag, body)


def _png(request: Request, etag: str, body: Callable[[], bytes | None]) -> Response:
    """The picture named ``etag``: 304 if the browser has it, else ``body()``, or the
    placeholder if that is None."""
    tag = f'"{etag}"'
    headers = {"ETag": tag, "Cache-Control": "private, no-cache"}
    if request.headers.get("if-none-match") == tag:
        return Response(status_code=304, headers=headers)
    picture = body()
    if picture is None:
        return placeholder_response()
    return Response(picture, media_type="image/png", headers=headers)


def placeholder_response() -> Response:
    """What an image gets while its chart is being drawn (or its figures reckoned): not
    cached, so the next visit asks again."""
    return Response(
        _placeholder(), media_type="image/svg+xml", headers={"Cache-Control": "no-store"}
    )


WAIT_S = 1.5
"""How long a request waits for its chart to be drawn before it is sent a placeholder."""
_CHARTS = Lane("charts")
"""The process's one chart thread: charts are drawn one at a time, off the event loop."""


def stop_charts(state: AppState, timeout_s: float = 30.0) -> None:
    """Wait for the app's charts being drawn (they read its database), at its shutdown."""
    _CHARTS.settle(state, timeout_s)


def _drawn(state: AppState, tag: str, draw: Callable[[], bytes]) -> bytes:
    """The chart ``tag``, drawn (under ``DRAWING``) unless another request had it drawn
    meanwhile, and kept in ``state.charts``."""
    body = state.charts.get(tag)
    if body is None:
        with DRAWING:
            body = draw()
        if len(state.charts) >= CACHE_SIZE:
            state.charts.clear()
        state.charts[tag] = body
    return body


@cache
def _placeholder() -> bytes:
    """What an image shows while its chart is being drawn (SVG: nothing to draw)."""
    return (
        b'<svg xmlns="http://www.w3.org/2000/svg" width="400" height="60">'
        b'<rect width="100%" height="100%" fill="#f4f5f8"/>'
        b'<text x="12" y="36" font-family="sans-serif" font-size="14" fill="#5e6675">'
        b"being drawn: reload in a moment</text></svg>"
    )


def stored_png(request: Request, etag: str, body: bytes) -> Response:
    """A stored picture named ``etag`` (no drawing, no cache of this process's): 304 if the
    browser has it."""
    return _png(request, etag, lambda: body)


COVERAGE_MARGINS = {"left": 0.08, "right": 0.98, "bottom": 0.15, "top": 0.9}
"""The room chart's axes within its figure, fixed: matplotlib's constrained layout would take a
third of the chart's drawing time (the console's most drawn chart, one per room page)."""


def coverage_chart(trials: Sequence[tuple[int, int, float]], title: str) -> bytes:
    """Coverage per trial, coloured by machine, with the best-so-far line."""
    fig = _figure(8.0, 3.4, constrained=False)
    fig.subplots_adjust(**COVERAGE_MARGINS)
    ax = fig.add_subplot()
    if trials:
        x = np.arange(1, len(trials) + 1)
        cov = np.array([c for _, _, c in trials])
        colours = [machine_colour(m) for _, m, _ in trials]
        ax.scatter(x, cov, c=colours, s=14, zorder=3, linewidths=0)
        ax.step(
            x,
            np.maximum.accumulate(cov),
            where="post",
            color="#1d2330",
            lw=1.4,
            label="best so far",
        )
        ax.legend(loc="lower right", fontsize=8, frameon=False)
        ax.set_xlim(0.5, len(trials) + 0.5)
    else:
        ax.text(0.5, 0.5, "no trials yet", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylim(0, 1)
    ax.set_xlabel("trial")
    ax.set_ylabel("coverage")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    return png(fig)


HEATMAP_PX = (900, 600)
HEATMAP_AXES = (0.08, 0.08, 0.78, 0.84)
"""The heatmap's size in pixels and its axes (left, bottom, width, height as figure fractions),
fixed so that a click on the image (an ``ismap`` link) names its cell."""


def heatmap_cell(x: int, y: int, rows: int, cols: int) -> tuple[int, int] | None:
    """The (row, column) of R under pixel (x, y) of the heatmap, or None outside it."""
    (w, h), (left, bottom, aw, ah) = HEATMAP_PX, HEATMAP_AXES
    fx = (x - left * w) / (aw * w)
    fy = (y - (1 - bottom - ah) * h) / (ah * h)
    if not (0 <= fx < 1 and 0 <= fy < 1) or rows == 0 or cols == 0:
        return None
    return int(fy * rows), int(fx * cols)


def heatmap_chart(
    R: npt.NDArray[np.float64], split_rows: int, machine_ids: Sequence[int], title: str
) -> bytes:
    """Rooms x machines; missing cells grey; a line between build rows and fleet rows."""
    rows, cols = R.shape
    from matplotlib import colormaps

    fig = _figure(HEATMAP_PX[0] / 100, HEATMAP_PX[1] / 100, constrained=False)
    ax = fig.add_axes(HEATMAP_AXES)
    cax = fig.add_axes((0.88, 0.08, 0.025, 0.84))
    cmap = colormaps["viridis"].with_extremes(bad="#d0d0d0")
    top = float(np.nanmax(R)) if np.isfinite(R).any() else 1.0
    im = ax.imshow(
        np.ma.masked_invalid(R),
        aspect="auto",
        interpolation="nearest",
        cmap=cmap,
        vmin=0,
        vmax=max(0.01, top),
    )
    if 0 < split_rows < rows:
        ax.axhline(split_rows - 0.5, color="#e15759", lw=1.5)
        ax.text(
            cols - 0.5,
            split_rows - 0.5,
            " fleet rows below ",
            color="#e15759",
            fontsize=8,
            ha="right",
            va="bottom",
        )
    ticks = [int(i) for i in np.linspace(0, cols - 1, min(cols, 12))] if cols else []
    ax.set_xticks(ticks, [str(machine_ids[i]) for i in ticks], fontsize=7)
    ax.tick_params(axis="y", labelsize=7)
    ax.set_xlabel("library machine", fontsize=8)
    ax.set_ylabel("row of R (build rows, then fleet rows)", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, cax=cax, label="coverage")
    return png(fig)


def regret_chart(curves: dict[str, Sequence[float]], title: str) -> bytes:
    """Mean regret per trial, one line per strategy."""
    fig = _figure(8.0, 3.8)
    ax = fig.add_subplot()
    for i, (name, curve) in enumerate(sorted(curves.items())):
        ax.plot(np.arange(1, len(curve) + 1), curve, label=name, color=_PALETTE[i % 14], lw=1.6)
    ax.set_xlabel("trial")
    ax.set_ylabel("average accumulated fractional regret")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize=8, frameon=False)
    return png(fig)


def _instruction(ins: dict[str, Any]) -> str:
    if ins.get("kind") == "spiral":
        return f"spiral v0={ins.get('v0', 0):g}"
    return f"drive v={ins.get('v', 0):g} w={ins.get('w', 0):g}"


def machine_diagram(machine_id: int, name: str, doc: str) -> bytes:
    """The state diagram of machine ``machine_id`` called ``name`` from its document (JSON),
    drawn under ``DRAWING``: what is stored in ``machines.diagram``."""
    with DRAWING:
        return state_diagram(json.loads(doc), f"machine {machine_id}: {name}")


def state_diagram(doc: dict[str, Any], title: str) -> bytes:
    """A machine's states on a circle, its transitions as arrows labelled with their events."""
    states = [s["name"] for s in doc.get("states", [])]
    n = max(1, len(states))
    angle = np.pi / 2 - 2 * np.pi * np.arange(n) / n
    pos = {s: (float(np.cos(a)), float(np.sin(a))) for s, a in zip(states, angle, strict=False)}
    if n == 1:
        pos = {states[0]: (0.0, 0.0)} if states else {}
    from matplotlib.patches import Circle, FancyArrowPatch

    fig = _figure(4.6, 4.0)
    ax = fig.add_subplot()
    ax.set_axis_off()
    ax.set_xlim(-1.7, 1.7)
    ax.set_ylim(-1.55, 1.55)
    ax.set_aspect("equal")
    loops: dict[str, list[str]] = {}
    for tr in doc.get("transitions", []):
        for target in dict.fromkeys(tr.get("to", [])):
            a, b = pos.get(tr["from"]), pos.get(target)
            if a is None or b is None:
                continue
            if target == tr["from"]:
                loops.setdefault(target, []).append(str(tr["on"]))
                continue
            arrow = FancyArrowPatch(
                a,
                b,
                arrowstyle="-|>",
                mutation_scale=12,
                lw=1.0,
                color="#5e6675",
                connectionstyle="arc3,rad=0.18",
                shrinkA=22,
                shrinkB=22,
            )
            ax.add_patch(arrow)
            mx, my = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
            dx, dy = b[0] - a[0], b[1] - a[1]
            ax.text(
                mx - 0.1 * dy,
                my + 0.1 * dx,
                str(tr["on"]),
                fontsize=7,
                ha="center",
                va="center",
                color="#2a62c9",
            )
    for s, (x, y) in pos.items():
        initial = s == doc.get("initial")
        ax.add_patch(
            Circle(
                (x, y),
                0.24,
                fc="#e3f1e6" if initial else "#eef0f4",
                ec="#1e7b34" if initial else "#1d2330",
                lw=2 if initial else 1,
            )
        )
        ax.text(x, y + 0.03, s, ha="center", va="center", fontsize=8, weight="bold")
        ins: dict[str, Any] = next(
            (st["instruction"] for st in doc["states"] if st["name"] == s), {}
        )
        ax.text(
            x, y - 0.33, _instruction(ins), ha="center", va="top", fontsize=6.5, color="#5e6675"
        )
        if s in loops:
            ax.text(
                x,
                y + 0.3,
                "↺ " + ", ".join(loops[s]),
                ha="center",
                va="bottom",
                fontsize=6.5,
                color="#2a62c9",
            )
    timers = ", ".join(f"{t['name']}={t['seconds']:g}s" for t in doc.get("timers", []))
    ax.set_title(title + (f"\ntimers: {timers}" if timers else ""), fontsize=9)
    return png(fig)
