"""Settings chosen on training rooms only: k by leave-one-room-out, the noise, the exploration c.

Test rooms never enter here. The run-to-run noise is measured by rerunning the library on a few
training rooms; the exploration scale c is the one that gives the Neo-Bandit the lowest regret
on training rooms held out of R one at a time, with outcomes drawn around their ratings with
that noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from fleetrec.build.executor import Executor
from fleetrec.build.tasks import RunsJob, runs_task
from fleetrec.experiment.stats import accumulated, fractional_regret
from fleetrec.experiment.trials import run_room
from server.recommend.knn import KnnPredictor, choose_k, leave_one_out_curve
from server.recommend.strategies import make_strategy
from simulator.settings import SimSettings

K_GRID = (1, 2, 3, 5, 8, 10, 15, 20, 30, 50, 75, 100, 150)
C_GRID = (0.0, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)


def knn_curve(R: npt.NDArray[np.float64], seed: int, rooms: int = 300) -> dict[str, Any]:
    """Leave-one-room-out RMSE of the kNN for every k of ``K_GRID``, and the chosen k."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0]))
    ks = tuple(k for k in K_GRID if k < R.shape[0])
    subset = rng.choice(R.shape[0], size=min(rooms, R.shape[0]), replace=False)
    curve = leave_one_out_curve(R, ks, rng=rng, rooms=subset)
    return {"chosen_k": int(choose_k(curve)), "curve": _jsonable(curve)}


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def measure_noise(
    executor: Executor,
    rooms: list[tuple[int, bytes]],
    machines: tuple[tuple[int, str], ...],
    settings: SimSettings,
    seed: int,
    runs: int = 3,
) -> dict[str, float]:
    """Pooled run-to-run variance of the library on some training rooms (fresh simulations)."""
    jobs = [
        RunsJob(b, "noise", seed, (room,), machines, runs, settings) for b, room in enumerate(rooms)
    ]
    variances = [
        r.coverage.var(axis=2, ddof=1).ravel() for r in executor.imap_unordered(runs_task, jobs)
    ]
    v = np.concatenate(variances)
    return {
        "variance": float(v.mean()),
        "sd": float(np.sqrt(v.mean())),
        "rooms": len(rooms),
        "runs": runs,
    }


@dataclass(frozen=True)
class NoisyOutcome:
    """A held-out training room's trial: its rating plus run-to-run noise, clipped to [0, 1]."""

    means: npt.NDArray[np.float64]
    sd: float
    rng: np.random.Generator

    def __call__(self, arm: int, t: int) -> float:
        """Coverage of trial ``t`` with machine ``arm``."""
        return float(np.clip(self.means[arm] + self.rng.normal(0.0, self.sd), 0.0, 1.0))


def tune_c(
    R: npt.NDArray[np.float64],
    k: int,
    min_overlap: int,
    noise_sd: float,
    trials: int,
    seed: int,
    rooms: int = 40,
    strategies: tuple[str, ...] = ("neo", "recommender"),
    grid: tuple[float, ...] = C_GRID,
) -> dict[str, Any]:
    """Final regret at ``trials`` for every c of the grid on held-out training rooms."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7E]))
    picks = rng.choice(R.shape[0], size=min(rooms, R.shape[0] - 1), replace=False)
    table: dict[str, dict[str, float]] = {name: {} for name in strategies}
    for q in picks:
        truth = R[q]
        ok = ~np.isnan(truth)
        means = np.where(ok, truth, 0.0)
        predictor = KnnPredictor(np.delete(R, q, axis=0), k, min_overlap)
        cov_o = float(truth[ok].max())
        for name in strategies:
            extra = {"noise_floor": noise_sd**2} if name == "neo" else {}
            for c in grid:
                strat = make_strategy(name, predictor, c=c, **extra)
                noise = np.random.default_rng(np.random.SeedSequence([seed, int(q), int(c * 1e6)]))
                outcome = NoisyOutcome(means, noise_sd, noise)
                choice_rng = np.random.default_rng(np.random.SeedSequence([seed, int(q), 1]))
                cov, _ = run_room(strat, R.shape[1], trials, outcome, choice_rng)
                final = float(accumulated(fractional_regret(cov_o, cov))[-1])
                table[name][repr(c)] = table[name].get(repr(c), 0.0) + final / len(picks)
    best = min(grid, key=lambda c: table["neo" if "neo" in table else strategies[0]][repr(c)])
    return {"chosen_c": best, "final_regret": table, "rooms": len(picks), "trials": trials}
