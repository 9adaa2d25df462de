"""One tree's figures, measured the same way on any tree (run it on two trees to compare them).

    PYTHONPATH=OLD_TREE python docs/results/sim/pair_bench.py    # the tree of fcdf267
    python docs/results/sim/pair_bench.py                        # this tree

The bench's moving machines (20 seeds each) as whole ``simulate`` calls beside the C yardstick
(``fleetrec_c_run``) on the same inputs, its 20 random machines (5 seeds, 10-minute runs, and 3
seeds of the build's 5-minute runs); every run timed three times, its fastest kept. Prints one
JSON line.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import fleetrec.bench.sim as bench
from simulator import SimSettings, compile_machine, simulate


def fastest(call: Callable[[], Any]) -> float:
    """The fastest of three timings of ``call``."""
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - t0)
    return best


def ms(values: list[float]) -> float:
    """Median in milliseconds."""
    return statistics.median(values) * 1e3


def main() -> None:
    """Measure and print."""
    after = hasattr(bench, "BEST_OF")
    c_module: Any = bench
    if after:
        import fleetrec.bench.sim_c as c_module
    room, s = bench.standard_room(), bench.BENCH_SETTINGS
    moving = {
        k: compile_machine(m, s.n_bumps, s.tick_s) for k, m in bench.moving_machines().items()
    }
    rand = [compile_machine(m, s.n_bumps, s.tick_s) for m in bench.standard_machines()]
    simulate(room, rand[0], 0, SimSettings(duration_s=1.0))
    fns, _ = c_module.build_c_kernel(tempfile.mkdtemp())
    yardstick = fns[0] if after else fns
    numba: dict[str, list[float]] = {k: [] for k in moving}
    c: dict[str, list[float]] = {k: [] for k in moving}
    for rep in range(20):
        for kind, m in moving.items():
            run = c_module.CRun(room, m, 7000 + rep, s)
            numba[kind].append(fastest(partial(simulate, room, m, 7000 + rep, s)))
            c[kind].append(fastest(partial(run, yardstick)))
    runs = [(1000 * rep + j, m) for rep in range(5) for j, m in enumerate(rand)]
    random_600 = [fastest(partial(simulate, room, m, seed, s)) for seed, m in runs]
    random_300 = [fastest(partial(simulate, room, m, seed, SimSettings())) for seed, m in runs[:60]]
    pooled = [t for ts in numba.values() for t in ts]
    out = {
        "tree": "after" if after else "before",
        "load_1min": os.getloadavg()[0],
        "ms_per_run_moving": ms(pooled),
        "ms_per_run_by_kind": {k: ms(v) for k, v in numba.items()},
        "ms_per_run_random": ms(random_600),
        "ms_per_run_random_300s": ms(random_300),
        "c_yardstick_ms_by_kind": {k: ms(v) for k, v in c.items()},
        "moving_over_c_bouncer": ms(pooled) / ms(c["bouncer"]),
        "moving_over_c_moving": ms(pooled) / ms([t for ts in c.values() for t in ts]),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
