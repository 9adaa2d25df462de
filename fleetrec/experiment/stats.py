"""Regret statistics: accumulated fractional regret, curves with 95% bands, paired tests."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

Z95 = 1.959963984540054


def fractional_regret(
    cov_o: float | npt.NDArray[np.float64], coverages: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Per-trial fractional regret (cov_o - cov_t) / cov_o."""
    return (cov_o - coverages) / cov_o


def accumulated(regret: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Average accumulated fractional regret at every trial t: the mean of the first t regrets."""
    return np.cumsum(regret, axis=-1) / np.arange(1, regret.shape[-1] + 1)


def curve_summary(curves: npt.NDArray[np.float64]) -> dict[str, Any]:
    """Mean curve over rooms (rows) with its 95% band, and the final regret with its s.e."""
    n = curves.shape[0]
    mean = curves.mean(axis=0)
    se = curves.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.zeros_like(mean)
    return {
        "final_regret": float(mean[-1]),
        "stderr": float(se[-1]),
        "curve": np.round(mean, 6).tolist(),
        "band_low": np.round(mean - Z95 * se, 6).tolist(),
        "band_high": np.round(mean + Z95 * se, 6).tolist(),
    }


def paired_tests(finals: dict[str, npt.NDArray[np.float64]]) -> list[dict[str, Any]]:
    """Paired t and Wilcoxon tests of final regret over the same rooms, for every pair."""
    names = list(finals)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            x, y = finals[a], finals[b]
            d = x - y
            if np.allclose(d, 0):
                t_p, w_p = 1.0, 1.0
            elif np.allclose(d, d[0]):  # a constant shift: certain, but no variance to test
                t_p, w_p = 0.0, float(stats.wilcoxon(x, y).pvalue)
            else:
                t_p = float(stats.ttest_rel(x, y).pvalue)
                w_p = float(stats.wilcoxon(x, y).pvalue)
            out.append({
                "a": a, "b": b, "mean_difference": float(d.mean()),
                "ratio": float(x.mean() / y.mean()) if y.mean() != 0 else None,
                "t_pvalue": t_p, "wilcoxon_pvalue": w_p, "a_better_rooms": int((d < 0).sum()),
                "b_better_rooms": int((d > 0).sum()), "rooms": int(d.size),
            })  # fmt: skip
    return out
