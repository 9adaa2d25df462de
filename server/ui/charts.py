"""Charts of the console, drawn on the server with matplotlib's object API (no pyplot state).

Each chart is a PNG named by an ETag built from what it shows (a room's trial count and last
trial, the matrix's size...): a browser that has it gets a 304, and a process keeps the last
few it drew.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
from fastapi import Request
from fastapi.responses import Response
from matplotlib import colormaps
from matplotlib.figure import Figure

from server.deps import AppState

CACHE_SIZE = 256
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


def png(fig: Figure) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    return buf.getvalue()


def chart_response(
    request: Request, state: AppState, etag: str, draw: Callable[[], bytes]
) -> Response:
    """The chart named ``etag``: 304 if the browser has it, else from the cache or drawn."""
    tag = f'"{etag}"'
    headers = {"ETag": tag, "Cache-Control": "private, no-cache"}
    if request.headers.get("if-none-match") == tag:
        return Response(status_code=304, headers=headers)
    body = state.charts.get(tag)
    if body is None:
        body = draw()
        if len(state.charts) >= CACHE_SIZE:
            state.charts.clear()
        state.charts[tag] = body
    return Response(body, media_type="image/png", headers=headers)


def coverage_chart(trials: Sequence[tuple[int, int, float]], title: str) -> bytes:
    """Coverage per trial, coloured by machine, with the best-so-far line."""
    fig = Figure(figsize=(8.0, 3.4), layout="constrained")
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


def heatmap_chart(
    R: npt.NDArray[np.float64], split_rows: int, machine_ids: Sequence[int], title: str
) -> bytes:
    """Rooms x machines; missing cells grey; a line between build rows and fleet rows."""
    rows, cols = R.shape
    fig = Figure(figsize=(9.0, 6.0), layout="constrained")
    ax = fig.add_subplot()
    cmap = colormaps["viridis"].with_extremes(bad="#d0d0d0")
    im = ax.imshow(
        np.ma.masked_invalid(R),
        aspect="auto",
        interpolation="nearest",
        cmap=cmap,
        vmin=0,
        vmax=max(0.01, float(np.nanmax(R)) if np.isfinite(R).any() else 1),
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
    ax.set_xlabel("library machine")
    ax.set_ylabel("room (build rows, then fleet rows)")
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=ax, label="coverage", shrink=0.8)
    return png(fig)


def regret_chart(curves: dict[str, Sequence[float]], title: str) -> bytes:
    """Mean regret per trial, one line per strategy."""
    fig = Figure(figsize=(8.0, 3.8), layout="constrained")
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
