"""The simulator benchmark: a standard furnished 300 x 180 room, 20 fixed machines, 10 minutes."""

from __future__ import annotations

import multiprocessing as mp
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

from simulator.machine import Machine, compile_machine
from simulator.room import Room
from simulator.run import simulate
from simulator.settings import SimSettings

BENCH_SETTINGS = SimSettings(duration_s=600.0)
BENCH_MACHINES = 20
BENCH_MACHINE_SEED = 0

_COMPILE_PROBE = """
import time
from simulator.run import simulate
from simulator.room import Room
from simulator.randmachine import random_machines
from simulator.settings import SimSettings
import numpy as np
free = np.ones((40, 40), bool); free[:2] = free[-2:] = False; free[:, :2] = free[:, -2:] = False
room, m = Room(free), random_machines(1, 0)[0]
room.geometry(SimSettings().radius2_cells)
t = time.perf_counter(); simulate(room, m, 0, SimSettings(duration_s=1.0))
print(time.perf_counter() - t)
"""


def standard_room() -> Room:
    """The benchmark's room: generated room 0 of seed 0 at exactly 300 x 180 cells."""
    from simulator.roomgen import generate_room

    return generate_room(0, 0, width_cells=300, height_cells=180, shape="rect")


def standard_machines() -> list[Machine]:
    """The benchmark's fixed 20 random machines."""
    from simulator.randmachine import random_machines

    return random_machines(BENCH_MACHINES, BENCH_MACHINE_SEED)


def compile_seconds() -> float:
    """numba's cold compile cost of the kernel, in a fresh process with an empty cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True, text=True,
            check=True,
        )  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


_worker_state: dict[str, Any] = {}


def _warm(_: int = 0) -> int:
    if "room" not in _worker_state:
        room = standard_room()
        machines = [
            compile_machine(m, BENCH_SETTINGS.n_bumps, BENCH_SETTINGS.tick_s)
            for m in standard_machines()
        ]
        _worker_state.update(room=room, machines=machines)
        simulate(room, machines[0], 0, SimSettings(duration_s=1.0))
    return 0


def _runs(job: tuple[int, int]) -> int:
    _warm()
    start, count = job
    room, machines = _worker_state["room"], _worker_state["machines"]
    for i in range(start, start + count):
        simulate(room, machines[i % len(machines)], i, BENCH_SETTINGS)
    return count


def bench_sim(
    repeats: int = 5, parallel_runs: int = 400, cores: int | None = None
) -> dict[str, Any]:
    """Figures of the benchmark as a JSON-ready dict (medians; compile time apart)."""
    room = standard_room()
    s = BENCH_SETTINGS
    machines = [compile_machine(m, s.n_bumps, s.tick_s) for m in standard_machines()]
    room.geometry(s.radius2_cells)
    t0 = time.perf_counter()
    simulate(room, machines[0], 0, SimSettings(duration_s=1.0))
    first_call = time.perf_counter() - t0
    times, coverages = [], []
    for rep in range(repeats):
        for j, m in enumerate(machines):
            t0 = time.perf_counter()
            r = simulate(room, m, rep * 1000 + j, s)
            times.append(time.perf_counter() - t0)
            coverages.append(r.coverage)
    med = statistics.median(times)
    n_cores = cores or os.cpu_count() or 1
    chunk = max(1, parallel_runs // (n_cores * 4))
    jobs = [(i, chunk) for i in range(0, parallel_runs, chunk)]
    with mp.get_context("spawn").Pool(n_cores, initializer=_warm) as pool:
        pool.map(_warm, range(n_cores * 2))
        t0 = time.perf_counter()
        done = sum(pool.map(_runs, jobs, chunksize=1))
        wall = time.perf_counter() - t0
    return {
        "ms_per_run": med * 1e3,
        "ms_per_run_p10": statistics.quantiles(times, n=10)[0] * 1e3,
        "ms_per_run_p90": statistics.quantiles(times, n=10)[-1] * 1e3,
        "ticks_per_s": s.n_ticks / med,
        "runs_per_s_all_cores": done / wall,
        "cores": n_cores,
        "compile_s": compile_seconds(),
        "first_call_s": first_call,
        "runs": len(times),
        "machines": len(machines),
        "mean_coverage": statistics.fmean(coverages),
        "room": {
            "rows": room.shape[0],
            "cols": room.shape[1],
            "floor_cells": room.geometry(s.radius2_cells).floor_cells,
        },
        "settings": s.record(),
    }
