"""One ``decide()`` at the paper's R: the kernels' path against its numpy twin, side by side.

R is the benchmarks' synthetic matrix (``knn.synthetic_ratings``: dense, rank 3) of the paper's
size, 1,000 rooms x 200 machines; each test room is one more row of the same model whose trials
measure its rating plus a run's noise (sd 0.154, the run-to-run spread measured on training
rooms), clipped to [0, 1]. Every strategy runs ``trials`` trials on each room under the
configuration's defaults; at every trial ``recommend.config.decide`` (served and evaluated) and
``recommend._decide_reference.decide`` (the same decision in numpy: its means recomputed from
the sums, numpy's generator, the numpy arithmetic, posteriors conditioned from scratch) are
timed one after the other, and must choose the same machines (``same_choices``; the index's
largest difference, ``max_score_diff``, is 0 but for the posteriors' rounding). Medians and
means over all trials, in microseconds.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from fleetrec.bench.knn import synthetic_ratings
from formats import stream
from recommend import RecommenderConfig, RoomHistory, build_strategy, decide
from recommend._decide_reference import decide as decide_reference

PAPER_STRATEGIES = ("random", "ucb", "recommender", "neo", "thompson", "latent", "gaussian",
                    "mixture")  # fmt: skip
RUN_SD = 0.154


def _us(times: list[float]) -> dict[str, float]:
    a = np.asarray(times) * 1e6
    return {"median_us": round(float(np.median(a)), 2), "mean_us": round(float(a.mean()), 2),
            "p90_us": round(float(np.quantile(a, 0.9)), 2)}  # fmt: skip


def bench_decide(
    strategies: tuple[str, ...] = PAPER_STRATEGIES, rooms: int = 1000, machines: int = 200,
    test_rooms: int = 3, trials: int = 300, seed: int = 0,
) -> dict[str, Any]:  # fmt: skip
    """Median ``decide()`` per strategy, the kernels' path and the numpy twin, in one run."""
    rng = stream(seed, "bench-decide")
    R = synthetic_ratings(rng, rooms + test_rooms, machines)
    truth, R = R[rooms:], R[:rooms]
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
        same, worst = True, 0.0
        for r in range(test_rooms):
            h = RoomHistory(machines)
            noise = stream(seed, "bench-decide", r)
            room = f"bench-room-{r}"
            for t in range(1, trials + 1):
                t0 = time.perf_counter()
                a = decide(strategy, config, room, t, h)
                t1 = time.perf_counter()
                b = decide_reference(strategy, config, room, t, h)
                t2 = time.perf_counter()
                fast.append(t1 - t0)
                slow.append(t2 - t1)
                same = same and a.arm == b.arm
                worst = max(worst, abs(a.score - b.score))
                h.update(a.arm, float(np.clip(truth[r, a.arm] + noise.normal(0, RUN_SD), 0, 1)))
        f, s = _us(fast), _us(slow)
        out[name] = {"kernels": f, "numpy": s, "same_choices": same, "max_score_diff": worst,
                     "speedup_median": round(s["median_us"] / f["median_us"], 2)}  # fmt: skip
    return {
        "rooms": rooms, "machines": machines, "test_rooms": test_rooms, "trials": trials,
        "recommender": config.model_dump(mode="json"), "strategies": out,
        "load_average_1min": round(os.getloadavg()[0], 2),
    }  # fmt: skip
