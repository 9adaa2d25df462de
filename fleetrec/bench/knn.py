"""The kNN as R grows: building the predictor and one prediction for all machines.

R is dense and low-rank like the build's (rooms x 200 machines); a room has measured 1, 5, 20 or
200 machines. Medians of repeated calls, after a warm-up call (numba's cache load kept out).

``bench_knn_scale``: R of a million rooms like a fleet's (a full training part and fleet rooms
that measured 30 to 200 machines, mostly their better ones, all noisy), the prediction with the
approximate index (``knn_candidates``) against the exact scan, its recall of the exact
neighbours, its phases timed alone, the memory, and a prediction's latency while another thread
builds a predictor over the same R (a reload).
"""

from __future__ import annotations

import dataclasses
import os
import resource
import threading
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from formats import stream
from recommend import KnnPredictor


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


def fleet_ratings(
    rng: np.random.Generator, rooms: int, machines: int, train: int, noise: float = 0.05,
    block: int = 100_000,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:  # fmt: skip
    """R like a fleet's and the machines' factors V: rank 3 (``synthetic_ratings``' model) plus
    ``noise``; the first ``train`` rows full (the build's), each other row rated on 30 to all
    machines, chosen by a noisy ranking of its true ratings (the strategies measure the better
    ones), NaN elsewhere."""
    V = rng.random((3, machines))
    R = np.empty((rooms, machines))
    for a in range(0, rooms, block):
        e = min(rooms, a + block)
        true = np.clip(rng.random((e - a, 3)) @ V * 0.4 + 0.05, 0, 1)
        R[a:e] = np.clip(true + rng.normal(0, noise, true.shape), 0, 1)
        fleet = np.arange(a, e) >= train
        if fleet.any():
            rated = rng.integers(min(30, machines), machines + 1, int(fleet.sum()))
            order = np.argsort(-(true[fleet] + rng.normal(0, 0.1, true[fleet].shape)), axis=1)
            rank = np.empty_like(order)
            np.put_along_axis(rank, order, np.arange(machines)[None, :], axis=1)
            rows = R[a:e][fleet]
            rows[rank >= rated[:, None]] = np.nan
            R[a:e][fleet] = rows
    return R, V


def _percentiles(times_s: list[float]) -> dict[str, float]:
    ms = np.asarray(times_s) * 1000
    return {"p50_ms": round(float(np.median(ms)), 3),
            "p99_ms": round(float(np.percentile(ms, 99)), 3),
            "max_ms": round(float(ms.max()), 3)}  # fmt: skip


def _rss_gb() -> float:
    with open("/proc/self/status") as f:
        kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
    return round(kb / 2**20, 2)


def bench_knn_scale(
    rooms: int = 1_000_000, machines: int = 200, train: int = 10_000, candidates: int = 32768,
    observed: tuple[int, ...] = (5, 20, 50, 200), queries: int = 200, exact_queries: int = 20,
    k: int = 50, min_overlap: int = 10, shrink: float = 5.0, seed: int = 0,
    sweep: tuple[int, ...] = (16384, 24576),
) -> dict[str, Any]:  # fmt: skip
    """p50/p99 of a prediction with the index, its recall, the exact scan, memory, a reload;
    with all machines measured, the same for each of ``sweep``'s candidates too."""
    rng = stream(seed, "knn-scale")
    t0 = time.perf_counter()
    R, V = fleet_ratings(rng, rooms, machines, train)
    made_s = time.perf_counter() - t0
    rss0 = _rss_gb()
    t0 = time.perf_counter()
    predictor = KnnPredictor(R, k, min_overlap, shrink=shrink, candidates=candidates)
    build_s = time.perf_counter() - t0
    index = predictor.index
    assert index is not None
    rss1 = _rss_gb()

    def room(m: int) -> npt.NDArray[np.float64]:
        obs = np.clip(rng.random(3) @ V * 0.4 + 0.05 + rng.normal(0, 0.05, machines), 0, 1)
        obs[rng.choice(machines, machines - m, replace=False)] = np.nan
        return obs

    def run(m: int, rooms_m: list[npt.NDArray[np.float64]], truth: list[set[int]]) -> Any:
        predictor.predict(rooms_m[0])  # warm-up
        times = []
        for obs in rooms_m:
            t = time.perf_counter()
            predictor.predict(obs)
            times.append(time.perf_counter() - t)
        recall = [len(want & set(predictor.neighbours(obs).tolist())) / max(1, len(want))
                  for obs, want in zip(rooms_m, truth, strict=False)]  # fmt: skip
        return {
            "observed": m, "indexed": bool(m > 8), **_percentiles(times),
            "candidates": predictor.index.candidates if predictor.index and m > 8 else 0,
            "recall": round(float(np.mean(recall)), 4),
            "recall_min": round(float(np.min(recall)), 4), "recall_rooms": len(recall),
            **({"phases_ms": _phases(predictor, rooms_m)} if m > 8 else {}),
        }  # fmt: skip

    results, swept = [], []
    for m in observed:
        rooms_m = [room(m) for _ in range(queries)]
        exact, truth = [], []
        for obs in rooms_m[:exact_queries]:
            t = time.perf_counter()
            truth.append(set(predictor.exact_neighbours(obs).tolist()))
            exact.append(time.perf_counter() - t)
        results.append(run(m, rooms_m, truth) | {"exact_scan": _percentiles(exact)})
        if m == machines:
            for c in sweep:
                predictor.index = dataclasses.replace(index, candidates=c)
                swept.append(run(m, rooms_m, truth))
            predictor.index = index
    reload = _during_reload(predictor, R, [room(machines) for _ in range(queries)])
    return {
        "rooms": rooms, "machines": machines, "train_rows": train, "k": k,
        "min_overlap": min_overlap, "shrink": shrink, "candidates": candidates,
        "scored_exactly": index.scored(k), "dims": int(index.directions.shape[0]),
        "rated_share": round(float(np.isfinite(R).mean()), 4), "make_s": round(made_s, 1),
        "build_s": round(build_s, 2), "leaves": int(index.box_lo.shape[0]),
        "predictor_gb": round(predictor.nbytes / 2**30, 3),
        "index_mb": round(index.nbytes / 2**20, 1),
        "rss_gb": {"with_R": rss0, "with_R_and_predictor": rss1},
        "results": results, "sweep": swept, "during_reload": reload,
        "threads": {v: os.environ.get(v) for v in
                    ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")},
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "max_rss_gb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, 2),
    }  # fmt: skip


def _phases(predictor: KnnPredictor, rooms: list[npt.NDArray[np.float64]]) -> dict[str, float]:
    """Medians of an indexed prediction's phases, each timed alone: the embedding and the leaves
    (the pool), the screen of the pool, then the rest (the selection, exact scoring, means)."""
    index = predictor.index
    assert index is not None
    k, p_min, shrink = predictor.k, predictor.min_overlap, predictor.shrink
    prior = shrink * predictor.typical_d2
    times: dict[str, list[float]] = {"pool": [], "screen": [], "predict": []}
    for obs in rooms:
        t0 = time.perf_counter()
        pos = index.pool(obs, k, prior, shrink)
        t1 = time.perf_counter()
        index.screen(obs, pos, p_min, prior, shrink)
        t2 = time.perf_counter()
        predictor.predict(obs)
        times["pool"].append(t1 - t0)
        times["screen"].append(t2 - t1)
        times["predict"].append(time.perf_counter() - t2)
    med = {key: float(np.median(v)) * 1000 for key, v in times.items()}
    med["rest"] = med["predict"] - med["pool"] - med["screen"]
    return {key: round(v, 3) for key, v in med.items()} | {"pool_rows": float(pos.shape[0])}


def _during_reload(
    predictor: KnnPredictor, R: npt.NDArray[np.float64], rooms: list[npt.NDArray[np.float64]]
) -> dict[str, Any]:
    """Predictions on this thread while another builds a predictor over R (and before it)."""
    before = []
    for obs in rooms:
        t = time.perf_counter()
        predictor.predict(obs)
        before.append(time.perf_counter() - t)
    built: dict[str, float] = {}

    def reload() -> None:
        t = time.perf_counter()
        KnnPredictor(R, predictor.k, predictor.min_overlap, shrink=predictor.shrink,
                     candidates=predictor.index.candidates if predictor.index else 0)  # fmt: skip
        built["s"] = time.perf_counter() - t

    thread = threading.Thread(target=reload)
    thread.start()
    during, i = [], 0
    while thread.is_alive():
        t = time.perf_counter()
        predictor.predict(rooms[i % len(rooms)])
        during.append(time.perf_counter() - t)
        i += 1
        time.sleep(0.005)  # a request every 5 ms or so, as a server's would come
    thread.join()
    return {"reload_s": round(built["s"], 2), "predictions": len(during),
            "before": _percentiles(before), "during": _percentiles(during)}  # fmt: skip
