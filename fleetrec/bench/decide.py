"""One ``decide()`` at the paper's R: the kernels' path against its numpy twin, side by side.

R is a built database's (``data``: ``fleetrec.experiment.data``), its first test rooms' trials
drawn from their bank as ``fleetrec evaluate`` draws them; or, without one, the benchmarks'
synthetic matrix (``knn.synthetic_ratings``: dense, rank 3) of the paper's size, 1,000 rooms x
200 machines, each test room one more row of the same model whose trials measure its rating plus
a run's noise (sd 0.154, the run-to-run spread measured on training rooms), clipped to [0, 1].

Every strategy runs ``trials`` trials on each room under the configuration's defaults. At every
trial ``recommend.config.decide`` (served and evaluated) and ``recommend.decide_reference``
(the same decision in numpy: its means recomputed from the sums, numpy's generator, the numpy
arithmetic, posteriors conditioned from scratch) are timed one after the other, and must choose
the same machines (``same_choices``; the index's largest difference, ``max_score_diff``, is 0
but for the posteriors' rounding). ``served`` is the kernels' path on the history rebuilt from
its sums at every trial, as the server rebuilds it from SQL (no posterior kept between
decisions). Medians, means and 90th percentiles over all trials, in microseconds.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from fleetrec.bench.knn import synthetic_ratings
from fleetrec.experiment.data import ExperimentData
from fleetrec.experiment.trials import BankOutcome
from formats import stream
from recommend import RecommenderConfig, RoomHistory, build_strategy, decide, decide_reference

PAPER_STRATEGIES = ("random", "ucb", "recommender", "neo", "thompson", "latent", "gaussian",
                    "mixture")  # fmt: skip
RUN_SD = 0.154


def _us(times: list[float]) -> dict[str, float]:
    a = np.asarray(times) * 1e6
    return {"median_us": round(float(np.median(a)), 2), "mean_us": round(float(a.mean()), 2),
            "p90_us": round(float(np.quantile(a, 0.9)), 2)}  # fmt: skip


def _synthetic(
    rooms: int, machines: int, test_rooms: int, seed: int
) -> tuple[npt.NDArray[np.float64], list[tuple[str, Callable[[int], float]]]]:
    rng = stream(seed, "bench-decide")
    R = synthetic_ratings(rng, rooms + test_rooms, machines)
    truth, R = R[rooms:], R[:rooms]

    def outcome(r: int) -> Callable[[int], float]:
        noise = stream(seed, "bench-decide", r)
        return lambda arm: float(np.clip(truth[r, arm] + noise.normal(0, RUN_SD), 0, 1))

    return R, [(f"bench-room-{r}", outcome(r)) for r in range(test_rooms)]


def _built(
    data: ExperimentData, test_rooms: int, seed: int
) -> tuple[npt.NDArray[np.float64], list[tuple[str, Callable[[int], float]]]]:
    def outcome(a: int) -> Callable[[int], float]:
        bank = BankOutcome(data.bank[a], stream(seed, data.test_ids[a], 1))
        return lambda arm: bank(arm, 0)

    n = min(test_rooms, len(data.test_ids))
    return data.R, [(data.test_names[a], outcome(a)) for a in range(n)]


def bench_decide(
    strategies: tuple[str, ...] = PAPER_STRATEGIES, rooms: int = 1000, machines: int = 200,
    test_rooms: int = 3, trials: int = 300, seed: int = 0, data: ExperimentData | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Median ``decide()`` per strategy, the kernels' path and the numpy twin, in one run."""
    R, rooms_of = (
        _synthetic(rooms, machines, test_rooms, seed)
        if data is None
        else _built(data, test_rooms, seed)
    )
    machines = R.shape[1]
    config = RecommenderConfig()
    predictor = config.predictor(R)
    out: dict[str, Any] = {}
    for name in strategies:
        strategy = build_strategy(name, config, predictor)
        warm = RoomHistory(machines)
        decide(strategy, config, "warm-up", 1, warm)
        decide_reference(strategy, config, "warm-up", 1, warm)
        fast: list[float] = []
        slow: list[float] = []
        served: list[float] = []
        same, worst = True, 0.0
        for room, outcome in rooms_of:
            h = RoomHistory(machines)
            for t in range(1, trials + 1):
                t0 = time.perf_counter()
                a = decide(strategy, config, room, t, h)
                t1 = time.perf_counter()
                b = decide_reference(strategy, config, room, t, h)
                t2 = time.perf_counter()
                rows = zip(range(machines), h.counts, h.sums, h.sumsq, strict=True)
                rebuilt = RoomHistory.from_sums(machines, rows)
                t3 = time.perf_counter()
                c = decide(strategy, config, room, t, rebuilt)
                served.append(time.perf_counter() - t3)
                fast.append(t1 - t0)
                slow.append(t2 - t1)
                same = same and c.arm == a.arm
                same = same and a.arm == b.arm
                worst = max(worst, abs(a.score - b.score))
                h.update(a.arm, outcome(a.arm))
        f, s = _us(fast), _us(slow)
        out[name] = {"kernels": f, "numpy": s, "served": _us(served), "same_choices": same,
                     "max_score_diff": worst,
                     "speedup_median": round(s["median_us"] / f["median_us"], 2)}  # fmt: skip
    return {
        "R": "built" if data is not None else "synthetic", "rooms": R.shape[0],
        "machines": machines, "test_rooms": len(rooms_of), "trials": trials,
        "recommender": config.model_dump(mode="json"), "strategies": out,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }  # fmt: skip
