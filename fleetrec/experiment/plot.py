"""The regret plot (the paper's Fig. 6): mean accumulated fractional regret with 95% bands.

Drawn with matplotlib's object API (``Figure``): no pyplot state, no backend chosen.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

LABELS = {
    "random": "Random search",
    "ucb": "UCB bandit",
    "recommender": "Recommender bandit",
    "neo": "Neo-Bandit",
    "neo-map": "neo-map (with the map)",
}


def _save(fig: Figure, path: str | Path) -> Path:
    """Lay the figure out and write it to ``path``."""
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    return out


def plot_regret(result: dict[str, Any], path: str | Path, title: str | None = None) -> Path:
    """Draw every strategy's curve with its band; x is the trial, y the regret."""
    fig = Figure(figsize=(10, 5), dpi=120)
    ax = fig.subplots()
    for name, s in result["strategies"].items():
        curve = np.asarray(s["curve"])
        t = np.arange(1, curve.size + 1)
        label = f"{LABELS.get(name, name)} ({s['final_regret']:.3f})"
        (line,) = ax.plot(t, curve, label=label, linewidth=1.6)
        ax.fill_between(
            t, s["band_low"], s["band_high"], color=line.get_color(), alpha=0.2, linewidth=0
        )
    ax.set_xlabel("trial")
    ax.set_ylabel("average accumulated fractional regret")
    ax.set_xlim(1, result["trials"])
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    ax.set_title(title or f"{result['rooms']} test rooms, {result['trials']} trials", fontsize=10)
    return _save(fig, path)


def plot_tuning(result: dict[str, Any], path: str | Path) -> Path:
    """How k was chosen: the kNN's leave-one-room-out RMSE, and the Neo-Bandit's held-out regret."""
    tuning = result["tuning"]
    fig = Figure(figsize=(11, 4.2), dpi=120)
    a, b = fig.subplots(1, 2)
    loo = tuning["knn_loo"]["curve"]
    ks = np.asarray(loo["ks"])
    rmse = np.asarray(loo["rmse"])
    for j, n in enumerate(loo["n_observed"]):
        a.plot(ks, rmse[:, j], marker="o", markersize=3, label=f"{n} machines seen")
    for j in range(len(loo["n_observed"])):
        a.axhline(loo["baseline"][j], color=f"C{j}", linestyle=":", linewidth=0.8)
    a.set_xscale("log")
    a.set_xlabel("k (neighbours)")
    a.set_ylabel("leave-one-room-out RMSE")
    a.set_title("kNN prediction error (dotted: database mean)", fontsize=10)
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    if "tuning" in tuning:
        table = tuning["tuning"]["final_regret"]
        k_values = sorted(int(k) for k in table)
        for c in next(iter(table.values())):
            if float(c) > 0.05:
                continue
            b.plot(
                k_values,
                [table[str(k)][c] for k in k_values],
                marker="o",
                markersize=3,
                label=f"c = {c}",
            )
        chosen = tuning["tuning"]
        b.axvline(chosen["chosen_k"], color="grey", linestyle="--", linewidth=0.8)
        b.set_title(
            f"{chosen['strategy']}, {chosen['rooms']} held-out training rooms, "
            f"{chosen['trials']} trials: k = {chosen['chosen_k']}, c = {chosen['chosen_c']:g}",
            fontsize=9,
        )
        b.set_xlabel("k (neighbours)")
        b.set_ylabel("final average accumulated regret")
        b.legend(fontsize=8)
        b.grid(alpha=0.3)
    return _save(fig, path)
