"""What the fleet's rooms joining R does to the regret of the rooms that come after them.

The test rooms arrive one after the other, as new robots of a fleet would. Each runs the
configuration's strategy for ``trials`` trials (outcomes from its bank), decided as the server
decides. In the *learning* arm, a room that the server's joining rule admits
(``server.library.fleet_rows``) then joins R with its measured means as a partial row; in the
*fixed* arm R stays the build's. With ``oracle``, a third arm lets every room join with the bank
mean of every machine: the most that rows of the fleet's rooms could give. All arms see the same
rooms in the same order with the same seeds, so the difference is the fleet's data alone.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from fleetrec.experiment.data import ExperimentData
from fleetrec.experiment.stats import accumulated, curve_summary, fractional_regret, paired_tests
from fleetrec.experiment.trials import BankOutcome, run_room
from formats import stream
from server import fleet_rows
from server.recommend import RecommenderConfig, build_strategy


def _measured_means(
    cov: npt.NDArray[np.float64], arms: npt.NDArray[np.int64], n_m: int
) -> npt.NDArray[np.float64]:
    means = np.full(n_m, np.nan)
    for m in np.unique(arms):
        means[m] = cov[arms == m].mean()
    return means


def fleet_learning(
    data: ExperimentData,
    config: RecommenderConfig,
    *,
    trials: int = 300,
    seed: int = 0,
    oracle: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """The arms over the test rooms in order; regret per arm, and by position in the fleet."""
    t0 = time.perf_counter()
    config.check_library(len(data.machine_ids))
    n_rooms, n_m = data.bank.shape[:2]
    cov_o = data.cov_o
    arms_ = ("fixed", "learning", *(("oracle",) if oracle else ()))
    finals = {a: np.zeros(n_rooms) for a in arms_}
    curves = {a: np.zeros((n_rooms, trials)) for a in arms_}
    joined: dict[str, list[npt.NDArray[np.float64]]] = {a: [] for a in arms_}
    fixed = config.predictor(data.R)
    bar = tqdm(total=n_rooms, desc="fleet", unit="room", disable=not progress)
    for i in range(n_rooms):
        for arm in arms_:
            rows = joined[arm]
            predictor = config.predictor(np.vstack([data.R, *rows])) if rows else fixed
            strategy = build_strategy(config.strategy, config, predictor)
            draw = stream(seed, data.test_ids[i], 1)
            outcome = BankOutcome(data.bank[i], draw)
            cov, picked = run_room(strategy, config, data.test_names[i], n_m, trials, outcome)
            curves[arm][i] = accumulated(fractional_regret(float(cov_o[i]), cov))
            finals[arm][i] = curves[arm][i, -1]
            if arm == "learning":
                means = _measured_means(cov, picked, n_m)
                if fleet_rows({i: means}, config):
                    rows.append(means[None, :])
            elif arm == "oracle":
                rows.append(data.bank[i].mean(axis=1)[None, :])
        bar.update(1)
    bar.close()
    halves = {"first_half": slice(0, n_rooms // 2), "second_half": slice(n_rooms // 2, n_rooms)}
    by_half = {
        h: {arm: float(finals[arm][sl].mean()) for arm in finals} for h, sl in halves.items()
    }
    second = {a: f[halves["second_half"]] for a, f in finals.items()}
    test = paired_tests({"learning": second["learning"], "fixed": second["fixed"]})[0]
    return {
        "rooms": n_rooms, "trials": trials, "joined": len(joined["learning"]),
        "ratio": test["ratio"], "p": test["t_pvalue"],
        "arms": {arm: curve_summary(curves[arm]) for arm in curves},
        "by_half": by_half,
        "paired_tests": paired_tests(finals),
        "paired_tests_second_half": paired_tests(second),
        "settings": {"recommender": config.model_dump(mode="json"), "seed": seed,
                     "oracle": oracle},
        "seconds": round(time.perf_counter() - t0, 2),
    }  # fmt: skip
