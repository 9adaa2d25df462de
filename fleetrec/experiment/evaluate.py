"""``fleetrec evaluate``: every strategy on every test room, the paper's Fig. 6 and Table I."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import Engine
from tqdm import tqdm

from fleetrec.build.executor import Executor
from fleetrec.experiment.data import ExperimentData, load_experiment_data, room_grids
from fleetrec.experiment.stats import accumulated, curve_summary, fractional_regret, paired_tests
from fleetrec.experiment.trials import Outcomes, StrategySpec, TrialsJob, TrialsResult, trials_task
from fleetrec.experiment.tune import (
    C_GRID,
    K_GRID,
    TuningRun,
    knn_curve,
    tune,
    validation_set,
)
from fleetrec.experiment.tune_map import tune_map
from recommend import RecommenderConfig

ROOMS_PER_BATCH = 10
EARLY = 10
"""The early trial whose regret is also tested in pairs (the issue's trial-10 goal)."""


@dataclass(frozen=True)
class EvaluateOptions:
    """What ``fleetrec evaluate`` was asked for; ``tune``: k, c and the noise floor chosen on
    training rooms instead of the configuration's."""

    strategies: tuple[str, ...]
    recommender: RecommenderConfig = field(default_factory=RecommenderConfig)
    trials: int = 300
    test_rooms: int | None = None
    outcomes: Outcomes = "bank"
    seed: int = 0
    tune: bool = False
    tune_rooms: int = 60
    tune_runs: int = 10
    tune_map: bool = False
    """neo-map's parameters (``tune_map.MAP_PARAMS``) chosen on the held-out training rooms too."""


def _tuned(
    data: ExperimentData, opts: EvaluateOptions, executor: Executor, engine: Engine,
    progress: bool = False,
) -> tuple[RecommenderConfig, dict[str, Any]]:  # fmt: skip
    """The configuration with the noise floor, k and c (``tune``) and neo-map's parameters
    (``tune_map``) chosen on training rooms."""
    out: dict[str, Any] = {"knn_loo": knn_curve(data.R, opts.seed)} if opts.tune else {}
    val = validation_set(
        engine, data, executor, opts.seed, opts.tune_rooms, opts.tune_runs, progress
    )
    out["noise"] = noise = val.noise()
    run = TuningRun(executor, data, val, opts.trials, opts.seed)
    config = opts.recommender
    if opts.tune:
        floor = noise["variance"]
        config = RecommenderConfig(**{**config.model_dump(), "noise_floor": floor})
        out["tuning"] = tuning = tune(run, config, ks=K_GRID, cs=C_GRID, progress=progress)
        k, c = tuning["chosen_k"], tuning["chosen_c"]
        config = RecommenderConfig(**{**config.model_dump(), "k": k, "c": c})
    if opts.tune_map:
        out["map_tuning"] = mt = tune_map(run, config)
        config = RecommenderConfig(**{**config.model_dump(), **mt["chosen"]})
    return config, out


def _specs(opts: EvaluateOptions) -> tuple[StrategySpec, ...]:
    """The strategies, each with its own overrides of the configuration's parameters."""
    return tuple(StrategySpec.parse(text) for text in opts.strategies)


def evaluate(
    engine: Engine, opts: EvaluateOptions, executor: Executor, *, progress: bool = True
) -> dict[str, Any]:
    """Run the experiment; return the result document (curves, table, tests, settings)."""
    t0 = time.perf_counter()
    data = load_experiment_data(engine, opts.test_rooms)
    opts.recommender.check_library(len(data.machine_ids))
    config, tuning = (
        _tuned(data, opts, executor, engine, progress)
        if opts.tune or opts.tune_map
        else (opts.recommender, {})
    )
    specs = _specs(opts)
    for spec in specs:
        config.check_overrides(spec.name, spec.params)
    grids = room_grids(engine, data.test_ids) if opts.outcomes == "simulate" else {}
    n = len(data.test_ids)
    jobs = [
        TrialsJob(
            batch=b, room_ids=data.test_ids[i : i + ROOMS_PER_BATCH],
            banks=data.bank[i : i + ROOMS_PER_BATCH],
            grids=tuple(grids.get(r, b"") for r in data.test_ids[i : i + ROOMS_PER_BATCH]),
            room_names=data.test_names[i : i + ROOMS_PER_BATCH],
            R=data.R, recommender=config, strategies=specs,
            trials=opts.trials, seed=opts.seed, outcomes=opts.outcomes,
            machine_docs=data.machine_docs, settings=data.params.sim,
            R_features=data.train_features,
            room_features=None if data.test_features is None
            else data.test_features[i : i + ROOMS_PER_BATCH],
        )
        for b, i in enumerate(range(0, n, ROOMS_PER_BATCH))
    ]  # fmt: skip
    coverage = np.zeros((n, len(specs), opts.trials))
    arms = np.zeros(coverage.shape, np.int64)
    bar = tqdm(total=n, desc="evaluate", unit="room", disable=not progress)
    for res in executor.imap_unordered(trials_task, jobs):
        _place(res, coverage, arms)
        bar.update(res.coverage.shape[0])
    bar.close()
    return _result(data, opts, specs, config, tuning, coverage, arms, time.perf_counter() - t0)


def _place(res: TrialsResult, coverage: np.ndarray, arms: np.ndarray) -> None:
    i = res.batch * ROOMS_PER_BATCH
    coverage[i : i + res.coverage.shape[0]] = res.coverage
    arms[i : i + res.arms.shape[0]] = res.arms


def _result(
    data: ExperimentData, opts: EvaluateOptions, specs: tuple[StrategySpec, ...],
    config: RecommenderConfig, tuning: dict[str, Any], coverage: np.ndarray, arms: np.ndarray,
    seconds: float,
) -> dict[str, Any]:  # fmt: skip
    cov_o = data.cov_o
    curves = accumulated(fractional_regret(cov_o[:, None, None], coverage))
    strategies: dict[str, Any] = {}
    finals: dict[str, np.ndarray] = {}
    early: dict[str, np.ndarray] = {}
    best = data.bank.mean(axis=2).argmax(axis=1)
    for s, spec in enumerate(specs):
        summary = curve_summary(curves[:, s, :])
        finals[spec.label] = curves[:, s, -1]
        early[spec.label] = curves[:, s, min(EARLY, opts.trials) - 1]
        summary["params"] = config.params_for(spec.name, spec.params)
        summary["found_best_rooms"] = int((arms[:, s, -1] == best).sum())
        strategies[spec.label] = summary
    return {
        "trials": opts.trials,
        "rooms": len(data.test_ids),
        "strategies": strategies,
        "paired_tests": paired_tests(finals),
        "paired_tests_early": {"trial": min(EARLY, opts.trials), "tests": paired_tests(early)},
        "table": [
            {"strategy": name, "final_regret": s["final_regret"], "stderr": s["stderr"]}
            for name, s in strategies.items()
        ],
        "settings": {
            "outcomes": opts.outcomes, "seed": opts.seed, "tuned": opts.tune,
            "recommender": config.model_dump(mode="json"),
            "build": data.params.model_dump(mode="json"),
            "cov_o": "best library machine's mean over the test bank's runs",
        },
        "tuning": tuning,
        "cov_o": {"mean": float(cov_o.mean()), "min": float(cov_o.min()),
                  "max": float(cov_o.max())},
        "seconds": round(seconds, 2),
    }  # fmt: skip
