"""numba's cache filled once before the suite's worker processes start.

On a fresh clone every ``@njit(cache=True)`` kernel compiles on its first call (about 45 s of
CPU in all here); the suite's workers, and the servers and pool workers the tests start, would
each compile the same kernels at once. ``python -m tests.numba_cache sim|knn|index`` compiles one
family; ``warm()`` runs them side by side and waits; afterwards every process loads the kernels
from the cache in a fraction of a second. The kNN's approximate index is a family of its own: its
kernels take about as long to compile as all the others together, so that the wait is about
half the CPU time on two cores rather than the index's and the exact scan's one after the other.
"""

from __future__ import annotations

import subprocess
import sys

from tests.paths import REPO


def _compile(family: str) -> None:
    if family == "sim":
        from simulator import warm_up

        warm_up()
        return
    import numpy as np

    from recommend.knn import KnnPredictor

    rng = np.random.default_rng(0)
    R = rng.random((400, 30))
    R[rng.random(R.shape) < 0.3] = np.nan
    obs = np.full(30, np.nan)
    obs[:12] = 0.5
    if family == "index":
        KnnPredictor(R, 5, 1, candidates=100).predict(obs)  # the index
        return
    KnnPredictor(R, 5, 1).predict(obs)  # the exact scan
    from recommend import RecommenderConfig, RoomHistory, build_strategy, decide

    config = RecommenderConfig(min_overlap=1, k=5)
    p = config.predictor(R)
    for name in ("random", "neo", "latent"):  # the stream, _choice and _posterior kernels
        strategy, h = build_strategy(name, config, p), RoomHistory(30)
        for t in (1, 2, 3):
            decide(strategy, config, "warm-up", t, h)
            h.update(0, 0.5)


def warm() -> None:
    """Compile (or load) every kernel family in a process of its own, side by side."""
    procs = [
        subprocess.Popen([sys.executable, "-m", "tests.numba_cache", family], cwd=REPO)
        for family in ("index", "sim", "knn")
    ]
    for proc in procs:
        if proc.wait() != 0:
            raise RuntimeError(f"warming numba's cache failed: {proc.args!r}")


if __name__ == "__main__":
    _compile(sys.argv[1])
