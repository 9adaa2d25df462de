"""``fleetrec evaluate``: every strategy on every test room, the paper's Fig. 6 and Table I."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import Engine
from tqdm import tqdm

from fleetrec.build.executor import Executor
from fleetrec.experiment.data import ExperimentData, load_experiment_data, room_grids
from fleetrec.experiment.stats import accumulated, curve_summary, fractional_regret, paired_tests
from fleetrec.experiment.trials import Outcomes, StrategySpec, TrialsJob, TrialsResult, trials_task
from fleetrec.experiment.tune import C_GRID, K_GRID, knn_curve, tune, validation_set

ROOMS_PER_BATCH = 10


@dataclass(frozen=True)
class EvaluateOptions:
    """What ``fleetrec evaluate`` was asked for (None: chosen on training rooms)."""

    strategies: tuple[str, ...]
    trials: int = 300
    test_rooms: int | None = None
    outcomes: Outcomes = "bank"
    seed: int = 0
    k: int | None = None
    c: float | None = None
    min_overlap: int = 1
    noise_floor: float | None = None
    tune_rooms: int = 60
    tune_runs: int = 10
    scale: bool = False


def _choose_settings(
    data: ExperimentData,
    opts: EvaluateOptions,
    executor: Executor,
    engine: Engine,
    progress: bool = False,
) -> dict[str, Any]:
    """The noise floor, k and c, from training rooms (unless given)."""
    out: dict[str, Any] = {"knn_loo": knn_curve(data.R, opts.seed)}
    val = validation_set(
        engine, data, executor, opts.seed, opts.tune_rooms, opts.tune_runs, progress
    )
    noise = val.noise()
    out["noise"] = noise
    floor = opts.noise_floor if opts.noise_floor is not None else noise["variance"]
    k, c = opts.k, opts.c
    if k is None or c is None:
        tuning = tune(
            executor, data, val, opts.trials, opts.seed, floor,
            ks=K_GRID if k is None else (k,), cs=C_GRID if c is None else (c,),
            min_overlap=opts.min_overlap, scale=opts.scale, progress=progress,
        )  # fmt: skip
        out["tuning"] = tuning
        k, c = tuning["chosen_k"], tuning["chosen_c"]
    out.update(k=k, c=c, noise_floor=floor)
    return out


def _specs(opts: EvaluateOptions, c: float, floor: float) -> tuple[StrategySpec, ...]:
    defaults = {
        "random": {}, "ucb": {"c": c}, "recommender": {"c": c},
        "neo": {"c": c, "noise_floor": floor},
        "thompson": {"noise_floor": floor}, "latent": {"c": c, "noise_floor": floor},
        "gaussian": {"c": c, "noise_floor": floor},
        "mixture": {"c": c, "noise_floor": floor},
    }  # fmt: skip
    specs = []
    for text in opts.strategies:
        name = text.split(":", 1)[0].strip()
        specs.append(StrategySpec.parse(text, defaults.get(name, {})))
    return tuple(specs)


def evaluate(
    engine: Engine, opts: EvaluateOptions, executor: Executor, *, progress: bool = True
) -> dict[str, Any]:
    """Run the experiment; return the result document (curves, table, tests, settings)."""
    t0 = time.perf_counter()
    data = load_experiment_data(engine, opts.test_rooms)
    chosen = _choose_settings(data, opts, executor, engine, progress)
    specs = _specs(opts, chosen["c"], chosen["noise_floor"])
    grids = room_grids(engine, data.test_ids) if opts.outcomes == "simulate" else {}
    n = len(data.test_ids)
    jobs = [
        TrialsJob(
            batch=b, room_ids=data.test_ids[i : i + ROOMS_PER_BATCH],
            banks=data.bank[i : i + ROOMS_PER_BATCH],
            grids=tuple(grids.get(r, b"") for r in data.test_ids[i : i + ROOMS_PER_BATCH]),
            R=data.R, k=chosen["k"], min_overlap=opts.min_overlap, strategies=specs,
            trials=opts.trials, seed=opts.seed, outcomes=opts.outcomes,
            machine_docs=data.machine_docs, settings=data.params.sim, scale=opts.scale,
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
    return _result(data, opts, specs, chosen, coverage, arms, time.perf_counter() - t0)


def _place(res: TrialsResult, coverage: np.ndarray, arms: np.ndarray) -> None:
    i = res.batch * ROOMS_PER_BATCH
    coverage[i : i + res.coverage.shape[0]] = res.coverage
    arms[i : i + res.arms.shape[0]] = res.arms


def _result(
    data: ExperimentData, opts: EvaluateOptions, specs: tuple[StrategySpec, ...],
    chosen: dict[str, Any], coverage: np.ndarray, arms: np.ndarray, seconds: float,
) -> dict[str, Any]:  # fmt: skip
    cov_o = data.cov_o
    curves = accumulated(fractional_regret(cov_o[:, None, None], coverage))
    strategies: dict[str, Any] = {}
    finals: dict[str, np.ndarray] = {}
    best = data.bank.mean(axis=2).argmax(axis=1)
    for s, spec in enumerate(specs):
        summary = curve_summary(curves[:, s, :])
        finals[spec.label] = curves[:, s, -1]
        summary["params"] = spec.params
        summary["found_best_rooms"] = int((arms[:, s, -1] == best).sum())
        strategies[spec.label] = summary
    return {
        "trials": opts.trials,
        "rooms": len(data.test_ids),
        "strategies": strategies,
        "paired_tests": paired_tests(finals),
        "table": [
            {"strategy": name, "final_regret": s["final_regret"], "stderr": s["stderr"]}
            for name, s in strategies.items()
        ],
        "settings": {
            "outcomes": opts.outcomes, "seed": opts.seed, "k": chosen["k"], "c": chosen["c"],
            "min_overlap": opts.min_overlap, "noise_floor": chosen["noise_floor"],
            "scale_rooms": opts.scale,
            "build": data.params.model_dump(mode="json"),
            "cov_o": "best library machine's mean over the test bank's runs",
        },
        "tuning": {key: chosen[key] for key in ("knn_loo", "noise", "tuning") if key in chosen},
        "cov_o": {"mean": float(cov_o.mean()), "min": float(cov_o.min()),
                  "max": float(cov_o.max())},
        "seconds": round(seconds, 2),
    }  # fmt: skip
