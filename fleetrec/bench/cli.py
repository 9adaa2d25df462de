"""How fast the command line answers: ``--help`` of every command and one ``simulate`` run.

Each figure is the median wall time of fresh processes (``sys.executable -m fleetrec.cli``);
``simulate`` runs once first so that numba's cache is warm, as on any machine after the first
run. ``numba_floor_s`` is the floor of any command that runs a compiled kernel, timed the same
way in the same run: a script that imports NumPy and numba and calls one trivial function from
numba's warm cache (numba's first call loads its CPU target's registries, which import
``scipy.linalg`` to look for BLAS). ``load_average_1min`` says how busy the machine was.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

COMMANDS = (
    "demo", "simulate", "render", "rooms", "machines", "build", "db", "evaluate",
    "fleet-learning", "serve", "tokens", "fleet", "loadtest", "bench",
)  # fmt: skip
HEAVY = ("matplotlib", "numba", "sqlalchemy", "dask", "scipy", "pydantic", "numpy", "fastapi")


NUMBA_FLOOR = """import numpy as np
from numba import njit

@njit(cache=True)
def total(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i]
    return s

total(np.zeros(3))
"""


def _wall(argv: list[str], repeats: int, cli: bool = True) -> float:
    times = []
    prefix = [sys.executable, "-m", "fleetrec.cli"] if cli else [sys.executable]
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([*prefix, *argv], check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_cli(repeats: int = 5) -> dict[str, Any]:
    """The figures as a JSON-ready dict (seconds)."""
    code = f"import sys, fleetrec.cli; print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    loaded = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout.split()
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    python_s = time.perf_counter() - t0
    out: dict[str, Any] = {
        "python_startup_s": python_s,
        "help_s": _wall(["--help"], repeats),
        "command_help_s": {c: _wall([c, "--help"], repeats) for c in COMMANDS},
        "heavy_modules_after_import_cli": loaded,
    }
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [sys.executable, "-m", "fleetrec.cli", "machines", "random", "--count", "1",
             "--out", tmp],
            check=True, capture_output=True,
        )  # fmt: skip
        machine = str(next(Path(tmp).glob("*.json")))
        argv = ["simulate", "--room", "generated:0:0", "--machine", machine]
        _wall(argv, 1)  # numba's cache warm
        out["simulate_one_run_s"] = _wall(argv, repeats)
        floor = Path(tmp) / "numba_floor.py"
        floor.write_text(NUMBA_FLOOR)
        _wall([str(floor)], 1, cli=False)  # its cache warm
        out["numba_floor_s"] = _wall([str(floor)], repeats, cli=False)
    out["command_help_max_s"] = max(out["command_help_s"].values())
    out["load_average_1min"] = os.getloadavg()[0]
    return out
