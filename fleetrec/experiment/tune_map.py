"""neo-map's parameters chosen on held-out training rooms only: weight, gate, k, trust, evidence.

The validation rooms are ``tune.validation_set``'s (the last training rooms, never library rooms,
with a bank of fresh runs of every library machine); they leave R and its map features, and
``neo-map`` runs on them for every point of the grid, beside the plain Neo-Bandit, through the
very code the evaluation runs (``trials_task``). The score of a point is the mean over the
checkpoints (trial 10 and the last trial) of its regret's ratio to the Neo-Bandit's there: the
issue's goals are such ratios, early and late. Test rooms never enter here.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import numpy.typing as npt

from fleetrec.experiment.trials import StrategySpec, trials_task
from fleetrec.experiment.tune import TuningRun, jsonable
from formats import derive_seed
from recommend import RecommenderConfig

MAP_GRID: dict[str, tuple[float, ...]] = {
    "map_weight": (0.25, 0.5, 1.0),
    "map_gate": (4.0, 16.0),
    "map_k": (10, 20, 40),
    "map_trust": (1.0, 1e6),
    "map_evidence": (2.0, 1e6),
}
"""The values each parameter takes in the grid (1e6: the rule it sets is off)."""
MAP_PARAMS = tuple(MAP_GRID)
"""The parameters the grid spans, in its order."""
CHECKPOINTS = (10,)
"""Trials where the ratio counts, besides the last."""

FloatArray = npt.NDArray[np.float64]


def map_grid(grid: dict[str, tuple[float, ...]] = MAP_GRID) -> tuple[StrategySpec, ...]:
    """``neo``, and ``neo-map`` at every point of ``grid`` (each of ``MAP_PARAMS`` a values)."""
    if set(grid) != set(MAP_PARAMS) or not all(grid.values()):
        raise ValueError(f"the neo-map grid needs at least one value of each of {MAP_PARAMS}")
    points = [
        dict(zip(MAP_PARAMS, values, strict=True))
        for values in itertools.product(*(grid[p] for p in MAP_PARAMS))
    ]
    specs = [
        StrategySpec(
            ",".join(f"{p.removeprefix('map_')}={v:g}" for p, v in point.items()), "neo-map", point
        )
        for point in points
    ]
    return (StrategySpec("neo", "neo"), *specs)


def ratio_score(curves: FloatArray, trials: int) -> FloatArray:
    """Per strategy (column 0 the plain Neo): the mean over the checkpoints of its mean regret's
    ratio to Neo's. ``curves``: accumulated regret, (rooms, strategies, trials)."""
    at = [t for t in CHECKPOINTS if t < trials] + [trials]
    mean = curves[:, :, [t - 1 for t in at]].mean(axis=0)  # (strategies, checkpoints)
    base = np.where(mean[0] > 0, mean[0], np.nan)
    return np.asarray(np.nanmean(mean / base, axis=1), dtype=np.float64)


def tune_map(
    run: TuningRun, config: RecommenderConfig, specs: tuple[StrategySpec, ...] | None = None
) -> dict[str, Any]:
    """Every grid point of ``neo-map`` on the validation rooms; the best by ``ratio_score``."""
    data, val, trials = run.data, run.val, run.trials
    if data.train_features is None:
        raise ValueError("neo-map's tuning needs the training rooms' map features (rebuild)")
    specs = specs or map_grid()
    f_rest = np.delete(data.train_features, val.rows, axis=0)
    f_val = data.train_features[val.rows]
    jobs = val.jobs(
        data, run.rest_matrix, config, specs, trials, seed=derive_seed(run.seed, "tune-map"),
        features=(f_rest, f_val),
    )  # fmt: skip
    curves = np.zeros((len(val.room_ids), len(specs), trials))
    for res in run.executor.imap_unordered(trials_task, jobs):
        i, regret = val.regret(jobs[res.batch], res.coverage)
        curves[i : i + regret.shape[0]] = regret
    score = ratio_score(curves, trials)
    best = 1 + int(np.argmin(score[1:]))
    at = [t for t in CHECKPOINTS if t < trials] + [trials]
    points = [
        {"label": s.label, "params": s.params, "score": float(score[j]),
         "regret": {str(t): float(curves[:, j, t - 1].mean()) for t in at}}
        for j, s in enumerate(specs)
    ]  # fmt: skip
    return {
        "strategy": "neo-map",
        "chosen": {k: specs[best].params[k] for k in MAP_PARAMS},
        "score": "mean over trials " + ", ".join(map(str, at)) + " of regret / neo's regret",
        "points": points,
        "rooms": len(val.room_ids),
        "trials": trials,
        "config": jsonable(config.model_dump(mode="json")),
    }
