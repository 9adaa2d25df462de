"""What the fleet's rooms joining R does to the regret of the rooms that come after them.

The test rooms arrive one after the other, as new robots of a fleet would. Each runs a strategy
for ``trials`` trials (outcomes from its bank). In the *learning* arm, a room that has measured
at least ``join_min`` machines then joins R with its measured means as a partial row (what the
server does with its fleet rooms); in the *fixed* arm R stays the build's. Both arms see the
same rooms in the same order with the same seeds, so the difference is the fleet's data alone.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from tqdm import tqdm

from fleetrec.experiment.data import ExperimentData
from fleetrec.experiment.stats import accumulated, curve_summary, fractional_regret, paired_tests
from fleetrec.experiment.trials import BankOutcome, run_room
from server.recommend.knn import KnnPredictor
from server.recommend.strategies import make_strategy


def fleet_learning(
    data: ExperimentData,
    *,
    strategy: str = "neo",
    params: dict[str, float] | None = None,
    k: int = 50,
    min_overlap: int = 1,
    trials: int = 300,
    join_min: int = 5,
    seed: int = 0,
    scale: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Both arms over the test rooms in order; regret per arm, and by position in the fleet."""
    t0 = time.perf_counter()
    n_rooms, n_m = data.bank.shape[:2]
    cov_o = data.cov_o
    finals = {"fixed": np.zeros(n_rooms), "learning": np.zeros(n_rooms)}
    curves = {"fixed": np.zeros((n_rooms, trials)), "learning": np.zeros((n_rooms, trials))}
    joined: list[np.ndarray] = []
    fixed = KnnPredictor(data.R, k, min_overlap, scale=scale)
    bar = tqdm(total=n_rooms, desc="fleet", unit="room", disable=not progress)
    for i in range(n_rooms):
        R = np.vstack([data.R, *joined]) if joined else data.R
        learning = KnnPredictor(R, k, min_overlap, scale=scale) if joined else fixed
        predictors = {"fixed": fixed, "learning": learning}
        for arm, predictor in predictors.items():
            s = make_strategy(strategy, predictor, **(params or {}))
            rng = np.random.default_rng(np.random.SeedSequence([seed, data.test_ids[i]]))
            draw = np.random.default_rng(np.random.SeedSequence([seed, data.test_ids[i], 1]))
            cov, arms = run_room(s, n_m, trials, BankOutcome(data.bank[i], draw), rng)
            curves[arm][i] = accumulated(fractional_regret(float(cov_o[i]), cov))
            finals[arm][i] = curves[arm][i, -1]
            if arm == "learning":
                means = np.full(n_m, np.nan)
                for m in np.unique(arms):
                    means[m] = cov[arms == m].mean()
                if np.isfinite(means).sum() >= join_min:
                    joined.append(means[None, :])
        bar.update(1)
    bar.close()
    halves = {"first_half": slice(0, n_rooms // 2), "second_half": slice(n_rooms // 2, n_rooms)}
    by_half = {
        h: {arm: float(finals[arm][sl].mean()) for arm in finals} for h, sl in halves.items()
    }
    return {
        "rooms": n_rooms, "trials": trials, "joined": len(joined),
        "arms": {arm: curve_summary(curves[arm]) for arm in curves},
        "by_half": by_half,
        "paired_tests": paired_tests(finals),
        "paired_tests_second_half": paired_tests(
            {a: f[halves["second_half"]] for a, f in finals.items()}
        ),
        "settings": {"strategy": strategy, "params": params or {}, "k": k,
                     "min_overlap": min_overlap, "join_min": join_min, "seed": seed,
                     "scale_rooms": scale},
        "seconds": round(time.perf_counter() - t0, 2),
    }  # fmt: skip
