"""What the fleet's rooms joining R does to the regret of the rooms that come after them.

The test rooms arrive one after the other, as new robots of a fleet would. Each runs the
configuration's strategy for ``trials`` trials (outcomes from its bank), decided as the server
decides. In the *learning* arm, a room that the server's joining rule admits
(``server.library.fleet_rows``) then joins R with its measured means as a partial row; in the
*fixed* arm R stays the build's. With ``oracle``, a third arm lets every room join with the bank
mean of every machine: the most that rows of the fleet's rooms could give. All arms see the same
rooms in the same order with the same seeds, so the difference is the fleet's data alone.

A strategy that reads maps (``neo-map``) gets each room's map features, and a room that joins R
brings its features with it: the rooms after it may find it among their neighbours in feature
space. The per-room regrets at trial ``EARLY`` and at the last trial are in the result
(``per_room``), so that two runs of the same rooms and seeds with two strategies can be compared
room by room (``paired_runs``).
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
from recommend import RecommenderConfig, build_strategy, strategy_class
from server import fleet_rows

EARLY = 10
"""The early trial whose per-room regret the result keeps, beside the last."""


def _measured_means(
    cov: npt.NDArray[np.float64], arms: npt.NDArray[np.int64], n_m: int
) -> npt.NDArray[np.float64]:
    means = np.full(n_m, np.nan)
    for m in np.unique(arms):
        means[m] = cov[arms == m].mean()
    return means


def _maps(
    data: ExperimentData, config: RecommenderConfig
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None:
    """The training and test rooms' map features, if the strategy reads maps."""
    if not strategy_class(config.strategy).needs_maps:
        return None
    if data.train_features is None or data.test_features is None:
        raise ValueError(f"{config.strategy} needs the rooms' map features (rebuild)")
    return data.train_features, data.test_features


def paired_runs(a: dict[str, Any], b: dict[str, Any], arm: str = "learning") -> dict[str, Any]:
    """Two fleet-learning results of the same rooms and seeds, room by room: the paired tests
    of ``arm``'s regret at the early and the last trial (``a`` the first of each pair)."""
    ra, rb = a["per_room"], b["per_room"]
    if ra["names"] != rb["names"] or (a["trials"], a["settings"]["seed"]) != (
        b["trials"], b["settings"]["seed"]
    ):  # fmt: skip
        raise ValueError("the two results are not of the same rooms, trials and seed")
    name_a, name_b = (
        a["settings"]["recommender"]["strategy"],
        b["settings"]["recommender"]["strategy"],
    )
    out: dict[str, Any] = {"arm": arm, "rooms": len(ra["names"])}
    for when in ("early", "final"):
        x, y = np.asarray(ra[when][arm]), np.asarray(rb[when][arm])
        out[when] = paired_tests({name_a: x, name_b: y})[0]
    out["early_trial"], out["final_trial"] = ra["early_trial"], a["trials"]
    return out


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
    maps = _maps(data, config)
    joined_maps: dict[str, list[npt.NDArray[np.float64]]] = {a: [] for a in arms_}
    fixed = config.predictor(data.R)
    fixed.room_features = None if maps is None else maps[0]
    bar = tqdm(total=n_rooms, desc="fleet", unit="room", disable=not progress)
    for i in range(n_rooms):
        for arm in arms_:
            rows = joined[arm]
            predictor = config.predictor(np.vstack([data.R, *rows])) if rows else fixed
            if rows and maps is not None:
                predictor.room_features = np.vstack([maps[0], *joined_maps[arm]])
            features = None if maps is None else maps[1][i]
            strategy = build_strategy(config.strategy, config, predictor)
            outcome = BankOutcome(data.bank[i], stream(seed, data.test_ids[i], 1))
            cov, picked = run_room(
                strategy, config, data.test_names[i], n_m, trials, outcome, features
            )
            curves[arm][i] = accumulated(fractional_regret(float(cov_o[i]), cov))
            finals[arm][i] = curves[arm][i, -1]
            row = None
            if arm == "learning":
                means = _measured_means(cov, picked, n_m)
                row = means if fleet_rows({i: means}, config) else None
            elif arm == "oracle":
                row = data.bank[i].mean(axis=1)
            if row is not None:
                rows.append(row[None, :])
                if maps is not None:
                    joined_maps[arm].append(maps[1][i : i + 1])
        bar.update(1)
    bar.close()
    halves = {"first_half": slice(0, n_rooms // 2), "second_half": slice(n_rooms // 2, n_rooms)}
    by_half = {
        h: {arm: float(finals[arm][sl].mean()) for arm in finals} for h, sl in halves.items()
    }
    early = min(EARLY, trials)
    per_room = {
        "names": list(data.test_names[:n_rooms]), "early_trial": early,
        "early": {a: np.round(c[:, early - 1], 6).tolist() for a, c in curves.items()},
        "final": {a: np.round(f, 6).tolist() for a, f in finals.items()},
    }  # fmt: skip
    second = {a: f[halves["second_half"]] for a, f in finals.items()}
    test = paired_tests({"learning": second["learning"], "fixed": second["fixed"]})[0]
    return {
        "rooms": n_rooms, "trials": trials, "joined": len(joined["learning"]),
        "ratio": test["ratio"], "p": test["t_pvalue"],
        "arms": {arm: curve_summary(curves[arm]) for arm in curves},
        "by_half": by_half,
        "paired_tests": paired_tests(finals),
        "paired_tests_second_half": paired_tests(second),
        "per_room": per_room,
        "settings": {"recommender": config.model_dump(mode="json"), "seed": seed,
                     "oracle": oracle},
        "seconds": round(time.perf_counter() - t0, 2),
    }  # fmt: skip
