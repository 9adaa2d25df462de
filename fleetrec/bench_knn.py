"""The kNN as R grows: building the predictor and one prediction for all machines.

R is dense and low-rank like the build's (rooms x 200 machines); a room has measured 1, 5, 20 or
200 machines. Medians of repeated calls, after a warm-up call (numba's cache load kept out).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import numpy.typing as npt

from formats import stream
from server.recommend import KnnPredictor


def synthetic_ratings(
    rng: np.random.Generator, rooms: int, machines: int
) -> npt.NDArray[np.float64]:
    """The benchmarks' R: dense and of rank 3 like the build's, 0.4 x (U V) + 0.05 within [0, 1]."""
    R: npt.NDArray[np.float64] = np.clip(
        rng.random((rooms, 3)) @ rng.random((3, machines)) * 0.4 + 0.05, 0, 1
    )
    return R


def _median_s(fn: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_knn(
    rooms: tuple[int, ...] = (1_000, 10_000, 100_000), machines: int = 200,
    observed: tuple[int, ...] = (1, 5, 20, 200), k: int = 50, min_overlap: int = 10,
    repeats: int = 20, seed: int = 0,
) -> dict[str, Any]:  # fmt: skip
    """Build and predict times for every size of R and number of measured machines."""
    rng = stream(seed)
    results = []
    for n in rooms:
        R = synthetic_ratings(rng, n, machines)
        t0 = time.perf_counter()
        predictor = KnnPredictor(R, k, min_overlap)
        build_s = time.perf_counter() - t0
        for m in observed:
            obs = np.full(machines, np.nan)
            cols = rng.choice(machines, size=m, replace=False)
            obs[cols] = R[0, cols] + rng.normal(0, 0.05, m)
            predictor.predict(obs)
            s = _median_s(lambda o=obs, p=predictor: p.predict(o), repeats)
            results.append({"rooms": n, "observed": m, "predict_ms": round(s * 1000, 4),
                            "build_s": round(build_s, 4)})  # fmt: skip
    return {"machines": machines, "k": k, "min_overlap": min_overlap, "results": results}
