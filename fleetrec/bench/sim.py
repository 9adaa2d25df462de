"""The simulator benchmark: a standard furnished 300 x 180 room, 10-minute runs.

Three groups of figures, each measured side by side in one run:

- ``ms_per_run``: the median over 20 fixed random machines (a third of which barely move), as
  before; ``ms_per_run_moving``: the median over machines that keep moving (a wall bouncer, a
  drive-ahead / back-off-and-turn machine, an outward spiral that turns away at walls), each the
  whole ``simulate`` call; ``ms_per_run_by_kind`` has both, machine by machine, and
  ``numba_kernel_ms_per_run_by_kind`` the kernel's call alone on prepared inputs. Every run is
  timed ``BEST_OF`` times (the clocks interleaved) and counts with its fastest time;
- ``c``: the same runs of the moving machines on two small C kernels (``csrc/bounce.c``),
  compiled with the system's gcc when the benchmark runs and timed interleaved with the numba
  runs: ``fleetrec_c_run``, the yardstick that does the whole work on every tick, and (under
  ``same_algorithm``) ``fleetrec_c_run_same``, the numba kernel's algorithm in C; ``null`` with a
  reason when there is no gcc;
- ``scaling``: runs per second of the build's own batches (``runs_task`` jobs through the build's
  process pool) over ``cores`` times the rate of the same jobs run inline on one core.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from typing import Any

from fleetrec.bench.sim_c import CRun, build_c_kernel
from formats import Machine
from simulator import (
    Room,
    SimSettings,
    compile_machine,
    numba_kernel,
    simulate,
)

BENCH_SETTINGS = SimSettings(duration_s=600.0)
BENCH_MACHINES = 20
BENCH_MACHINE_SEED = 0
BEST_OF = 3

_COMPILE_PROBE = """
import time
from simulator.run import warm_up
t = time.perf_counter(); warm_up(batch=False)
print(time.perf_counter() - t)
"""


def standard_room() -> Room:
    """The benchmark's room: generated room 0 of seed 0 at exactly 300 x 180 cells."""
    from simulator import generate_room

    return generate_room(0, 0, width_cells=300, height_cells=180, shape="rect")


def standard_machines() -> list[Machine]:
    """The benchmark's fixed 20 random machines."""
    from simulator import random_machines

    return random_machines(BENCH_MACHINES, BENCH_MACHINE_SEED)


def _machine(
    states: list[tuple[str, dict[str, Any]]],
    transitions: list[tuple[str, str, list[str]]],
    timers: dict[str, float],
) -> Machine:
    return Machine.from_dict(
        {
            "states": [{"name": n, "instruction": ins} for n, ins in states],
            "initial": states[0][0],
            "timers": [{"name": k, "seconds": v} for k, v in timers.items()],
            "transitions": [{"from": f, "on": e, "to": t} for f, e, t in transitions],
        }
    )


def moving_machines() -> dict[str, Machine]:
    """Machines that keep moving: the figures a random sample of machines under-weights."""

    def drive(v: float, w: float) -> dict[str, Any]:
        return {"kind": "drive", "v": v, "w": w}

    return {
        # straight ahead; at a wall spin left or right (at random) for 0.4 s
        "bouncer": _machine(
            [("go", drive(1.0, 0.0)), ("left", drive(0.0, 0.6)), ("right", drive(0.0, -0.6))],
            [("go", "collision", ["left", "right"]), ("left", "t", ["go"]), ("right", "t", ["go"])],
            {"t": 0.4},
        ),
        # ahead; on a collision or the front bump back off for 0.5 s, turn for 0.3 s, go on
        "backoff": _machine(
            [("ahead", drive(1.0, 0.0)), ("back", drive(-0.5, 0.0)), ("turn", drive(0.0, 0.8))],
            [
                ("ahead", "collision", ["back"]),
                ("ahead", "bump1", ["back"]),
                ("back", "t_back", ["turn"]),
                ("turn", "t_turn", ["ahead"]),
            ],
            {"t_back": 0.5, "t_turn": 0.3},
        ),
        # an outward spiral; at a wall turn away for 0.35 s and start a new spiral
        "spiral": _machine(
            [("spiral", {"kind": "spiral", "v0": 6.0}), ("away", drive(0.2, 1.0))],
            [
                ("spiral", "collision", ["away"]),
                ("spiral", "bump1", ["away"]),
                ("away", "t", ["spiral"]),
            ],
            {"t": 0.35},
        ),
    }


def compile_seconds() -> float:
    """numba's cold compile cost of the kernel: ``warm_up`` (one short run, its small room's set-up
    included) in a fresh process with an empty cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", _COMPILE_PROBE], env=env, capture_output=True, text=True,
            check=True,
        )  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


# -- scaling on the build's batches -------------------------------------------------------------
def _scaling_jobs(room: Room, n_jobs: int, runs: int) -> list[Any]:
    from fleetrec.build.tasks import RunsJob

    docs = tuple((i, m.to_json(indent=None)) for i, m in enumerate(standard_machines()))
    data = room.to_bytes()
    return [RunsJob(b, "bank", b, ((b, data),), docs, runs, BENCH_SETTINGS) for b in range(n_jobs)]


def _pid_after(delay_s: float) -> int:
    time.sleep(delay_s)
    return os.getpid()


def _cpu_s(pids: set[int]) -> float | None:
    """User + system CPU seconds of these processes so far (Linux's /proc), or None."""
    total = 0.0
    try:
        for pid in pids:
            with open(f"/proc/{pid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None
    return total


def scaling(room: Room, cores: int, parallel_runs: int) -> dict[str, Any]:
    """The build's ``runs_task`` batches: inline on one core, then on the build's pool.

    Beside the wall-clock rates, the CPU seconds each side got: on a machine that others load,
    ``cpu_share_*`` (CPU seconds per wall second and core) bound ``scaling`` whatever the pool
    does, and ``cpu_efficiency`` (runs per CPU second, pool over inline) is what the pool costs.
    """
    from fleetrec.build.executor import InlineExecutor, PoolExecutor
    from fleetrec.build.tasks import runs_task

    n_jobs = cores * 4
    runs = max(1, parallel_runs // (BENCH_MACHINES * n_jobs))
    jobs = _scaling_jobs(room, n_jobs, runs)
    per_job = BENCH_MACHINES * runs
    inline = InlineExecutor()
    list(inline.imap_unordered(runs_task, jobs[:1]))  # warm
    n_inline = max(2, n_jobs // cores)
    c0, t0 = time.process_time(), time.perf_counter()
    list(inline.imap_unordered(runs_task, jobs[:n_inline]))
    wall1, cpu1 = time.perf_counter() - t0, time.process_time() - c0
    one = per_job * n_inline / wall1
    pool = PoolExecutor(cores)
    try:
        # every worker started (numba loaded by the pool's initializer) before the clock starts
        pids: set[int] = set()
        for _ in range(20):
            pids = set(pool.imap_unordered(_pid_after, [0.2] * cores))
            if len(pids) == cores:
                break
        list(pool.imap_unordered(runs_task, jobs[:cores]))
        cpu_before, t0 = _cpu_s(pids), time.perf_counter()
        done = sum(r.coverage.size for r in pool.imap_unordered(runs_task, jobs))
        wall = time.perf_counter() - t0
        cpu_after = _cpu_s(pids)
    finally:
        pool.close()
    out: dict[str, Any] = {
        "runs_per_s_one_core": one,
        "runs_per_s_all_cores": done / wall,
        "scaling": done / wall / (cores * one),
        "jobs": len(jobs),
        "runs_per_job": per_job,
        "cpu_share_inline": cpu1 / wall1,
        "cpu_share_pool": None,
        "cpu_efficiency": None,
    }
    if cpu_before is not None and cpu_after is not None and cpu_after > cpu_before:
        cpu = cpu_after - cpu_before
        out["cpu_share_pool"] = cpu / wall / cores
        out["cpu_efficiency"] = (done / cpu) / (per_job * n_inline / cpu1)
    return out


def _fastest(calls: dict[str, Callable[[], Any]]) -> tuple[dict[str, float], dict[str, Any]]:
    """Each call timed ``BEST_OF`` times, the calls interleaved: its fastest time, its result.

    The same run repeated does the same work; on a machine that others load, its fastest time
    is its cost without the time slices of other processes that fell inside it.
    """
    best = dict.fromkeys(calls, math.inf)
    out: dict[str, Any] = {}
    for _ in range(BEST_OF):
        for name, call in calls.items():
            t0 = time.perf_counter()
            out[name] = call()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best, out


def bench_sim(
    repeats: int = 5, parallel_runs: int = 4000, cores: int | None = None
) -> dict[str, Any]:
    """Figures of the benchmark as a JSON-ready dict (medians; compile time apart)."""
    room = standard_room()
    s = BENCH_SETTINGS
    machines = [compile_machine(m, s.n_bumps, s.tick_s) for m in standard_machines()]
    moving = {k: compile_machine(m, s.n_bumps, s.tick_s) for k, m in moving_machines().items()}
    room.geometry(s.radius2_cells)
    t0 = time.perf_counter()
    simulate(room, machines[0], 0, SimSettings(duration_s=1.0))
    first_call = time.perf_counter() - t0
    times, coverages = [], []
    for rep in range(repeats):
        for j, m in enumerate(machines):
            best, got = _fastest({"numba": partial(simulate, room, m, rep * 1000 + j, s)})
            times.append(best["numba"])
            coverages.append(got["numba"].coverage)
    med = statistics.median(times)
    with tempfile.TemporaryDirectory() as tmp:
        c_fns, c_info = build_c_kernel(tmp)
        clocks = ("numba", "kernel", "c", "c_same")
        by: dict[str, dict[str, list[float]]] = {c: {k: [] for k in moving} for c in clocks}
        agree = True
        for rep in range(max(repeats * 4, 10)):
            for kind, m in moving.items():
                seed = 7000 + rep
                c_run = CRun(room, m, seed, s)
                calls: dict[str, Callable[[], Any]] = {
                    "numba": partial(simulate, room, m, seed, s),
                    "kernel": partial(numba_kernel, c_run.inputs, False),
                }
                for clock, fn in zip(("c", "c_same"), c_fns or (), strict=True):
                    calls[clock] = partial(c_run, fn, same=clock == "c_same")
                best, got = _fastest(calls)
                for clock, t in best.items():
                    by[clock][kind].append(t)
                r = got["numba"]
                want = (r.covered_cells, list(r.events.values()), r.transitions)
                agree &= all(got[c] == want for c in ("c", "c_same") if c in got)
    ms = {c: {k: statistics.median(v) * 1e3 for k, v in d.items() if v} for c, d in by.items()}
    pooled = {c: statistics.median(t for ts in d.values() for t in ts) * 1e3
              for c, d in by.items() if d["bouncer"]}  # fmt: skip
    ms_moving = pooled["numba"]
    c_out: dict[str, Any] | None = None
    if c_fns is not None:
        c_out = {
            "compiler": c_info,
            "source": "fleetrec/bench/csrc/bounce.c",
            "ms_per_run_bouncer": ms["c"]["bouncer"],
            "ms_per_run_moving": pooled["c"],
            "ms_per_run_by_kind": ms["c"],
            "same_results_as_numba": agree,
            "moving_over_c_bouncer": ms_moving / ms["c"]["bouncer"],
            "moving_over_c_moving": ms_moving / pooled["c"],
            "same_algorithm": {
                "function": "fleetrec_c_run_same",
                "ms_per_run_moving": pooled["c_same"],
                "ms_per_run_by_kind": ms["c_same"],
                "numba_kernel_over_c_moving": pooled["kernel"] / pooled["c_same"],
                "numba_simulate_over_c_moving": ms_moving / pooled["c_same"],
            },
        }
    n_cores = cores or os.cpu_count() or 1
    sc = scaling(room, n_cores, parallel_runs)
    return {
        "ms_per_run": med * 1e3,
        "ms_per_run_p10": statistics.quantiles(times, n=10)[0] * 1e3,
        "ms_per_run_p90": statistics.quantiles(times, n=10)[-1] * 1e3,
        "ms_per_run_moving": ms_moving,
        "ms_per_run_by_kind": {"random": med * 1e3, **ms["numba"]},
        "numba_kernel_ms_per_run_moving": pooled["kernel"],
        "numba_kernel_ms_per_run_by_kind": ms["kernel"],
        "moving_runs": sum(len(v) for v in by["numba"].values()),
        "c": c_out,
        "c_unavailable": None if c_fns is not None else c_info,
        "ticks_per_s": s.n_ticks / med,
        "runs_per_s_all_cores": sc["runs_per_s_all_cores"],
        "runs_per_s_one_core": sc["runs_per_s_one_core"],
        "scaling": sc["scaling"],
        "scaling_jobs": {"jobs": sc["jobs"], "runs_per_job": sc["runs_per_job"]},
        "scaling_cpu": {k: sc[k] for k in ("cpu_share_inline", "cpu_share_pool", "cpu_efficiency")},
        "cores": n_cores,
        "load_average_1min": os.getloadavg()[0],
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
