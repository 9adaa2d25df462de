"""The regret plot (the paper's Fig. 6): mean accumulated fractional regret with 95% bands."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

LABELS = {
    "random": "Random search",
    "ucb": "UCB bandit",
    "recommender": "Recommender bandit",
    "neo": "Neo-Bandit",
}


def plot_regret(result: dict[str, Any], path: str | Path, title: str | None = None) -> Path:
    """Draw every strategy's curve with its band; x is the trial, y the regret."""
    fig, ax = plt.subplots(figsize=(8, 5), dpi=120)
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
    ax.legend(loc="upper right", fontsize=9)
    ax.set_title(title or f"{result['rooms']} test rooms, {result['trials']} trials", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
