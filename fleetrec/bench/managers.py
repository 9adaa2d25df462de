"""``fleetrec bench managers``: the server's workers under the own supervisor and under gunicorn,
alternating, on the same database.

Each manager serves the fleet app with the same uvicorn settings (``--workers``, asyncio, one
listening socket per worker with ``SO_REUSEPORT``): the own one is ``fleetrec serve``
(``server/supervisor.py``), gunicorn is ``python -m fleetrec.bench.gunicorn_side`` (gunicorn's
arbiter, ``uvicorn-worker``'s worker class, ``reuse_port``). For each repetition, in turn (the
order swapped every other one), each manager is started on the database and measured by wrk
(``fleetrec/bench/lua/trial.lua``, one connection per room), after 2 s of load not counted:

1. ``load``: trials per second; halfway, the connections each worker holds (``/proc``);
2. ``kill``: one worker killed (SIGKILL) a third into the load: the reports acknowledged (201)
   against those stored (by decision id), the errors wrk saw, the seconds until a new worker
   listens in its place (``replaced_s``: gunicorn's listens from its fork, the own supervisor's
   once it is warm) and until it has accepted a connection (``serving_s``);
3. ``reload``: SIGHUP to the manager a third into the load (each replaces its workers), counted
   the same way.

The JSON gives every run and, per engine and manager, the medians over the repetitions (those
of ``replaced_s`` and ``serving_s`` over the runs where it happened within the phase, null if in
none).
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sqlalchemy import select

from fleetrec.bench.server import WRK_SCRIPT, _database, _robot_tokens, _seeded
from fleetrec.bench.sockets import connections_by_pid, listening, listening_workers
from fleetrec.live import ServerProcess, free_port, serve_command
from server.db import Trial, create_db_engine

MANAGERS = ("own", "gunicorn")


def manager_command(manager: str, url: str, port: int, workers: int) -> list[str]:
    """The fleet app on ``port`` under ``manager``."""
    if manager == "own":
        return serve_command(url, port, workers)
    return [sys.executable, "-m", "fleetrec.bench.gunicorn_side", "server.app:create_app", "--port",
            str(port), "--workers", str(workers)]  # fmt: skip


def _stored_ids(url: str) -> set[str]:
    engine = create_db_engine(url)
    try:
        with engine.connect() as conn:
            return {str(d) for d in conn.execute(select(Trial.decision_id)).scalars()}
    finally:
        engine.dispose()


def _wrk(base: str, clients: int, seconds: float, token: str, acked: Path | None = None
         ) -> subprocess.Popen[str]:  # fmt: skip
    env = {**os.environ, "FLEETREC_TOKEN": token, "FLEETREC_ROOMS": str(clients),
           "FLEETREC_MODE": "trial", "FLEETREC_NEXT": "1", "FLEETREC_THREADS": "2"}  # fmt: skip
    if acked is not None:
        env["FLEETREC_ACKED"] = str(acked)
    return subprocess.Popen(
        ["wrk", "-t", "2", "-c", str(clients), "-d", f"{max(1, round(seconds))}s", "--timeout",
         "10s", "-s", str(WRK_SCRIPT), base],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip


def _result(proc: subprocess.Popen[str]) -> dict[str, Any]:
    out, err = proc.communicate(timeout=120)
    line = next((ln for ln in out.splitlines() if ln.startswith("{")), None)
    if line is None:
        raise RuntimeError(f"wrk failed: {err[-2000:]}")
    result: dict[str, Any] = json.loads(line)
    return result


def _wait(done: Callable[[], bool], seconds: float) -> float | None:
    """Seconds until ``done()`` holds (polled every 50 ms), or None after ``seconds``."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        if done():
            return round(time.monotonic() - t0, 2)
        time.sleep(0.05)
    return None


def _ready(server: ServerProcess, workers: int) -> list[int]:
    assert server.proc is not None
    master, port = server.proc.pid, server.port
    if _wait(lambda: len(listening_workers(master, port)) == workers, 120) is None:
        raise RuntimeError(f"{workers} workers did not listen: {server.log.read_text()[-2000:]}")
    return listening_workers(master, port)


def _load(server: ServerProcess, clients: int, seconds: float, token: str, workers: int
          ) -> dict[str, Any]:  # fmt: skip
    pids = _ready(server, workers)
    proc = _wrk(server.base, clients, seconds, token)
    time.sleep(seconds / 2)
    spread = connections_by_pid(server.port, pids)
    out = _result(proc)
    out["connections_by_worker"] = sorted(spread.values(), reverse=True)
    return out


def _fault(server: ServerProcess, url: str, clients: int, seconds: float, token: str,
           workers: int, fault: str, tmp: Path) -> dict[str, Any]:  # fmt: skip
    """``fault`` (``kill``: SIGKILL to a worker; ``reload``: SIGHUP to the manager) a third
    into a load; what the clients saw and what was stored."""
    assert server.proc is not None
    master, port = server.proc.pid, server.port
    old = _ready(server, workers)
    before = _stored_ids(url)
    acked_prefix = tmp / f"acked-{fault}-{time.monotonic_ns()}"
    proc = _wrk(server.base, clients, seconds, token, acked_prefix)
    time.sleep(seconds / 3)
    new_needed = 1 if fault == "kill" else workers
    os.kill(*((old[0], signal.SIGKILL) if fault == "kill" else (master, signal.SIGHUP)))

    def new_workers() -> list[int]:
        return sorted(set(listening_workers(master, port)) - set(old))

    def replaced() -> bool:
        return len(new_workers()) >= new_needed and listening(port) == workers

    def serving() -> bool:  # each new worker has accepted a connection
        new = new_workers()
        return len(new) >= new_needed and min(connections_by_pid(port, new).values()) > 0

    t0 = time.monotonic()
    back = _wait(replaced, seconds)
    left = seconds - (time.monotonic() - t0)
    serves = _wait(serving, left) if back is not None else None
    out = _result(proc)
    acked = [ln for f in tmp.glob(acked_prefix.name + "-*") for ln in f.read_text().split()]
    stored = _stored_ids(url) - before
    out.update(
        fault=fault, reports_acked=len(acked), reports_stored=len(stored),
        lost=len(set(acked) - stored), errors_seen=out["errors"] + out["socket_errors"],
        replaced_s=back,
        serving_s=None if serves is None or back is None else round(back + serves, 2),
    )  # fmt: skip
    return out


def _runs(manager: str, url: str, token: str, clients: int, seconds: float, workers: int,
          tmp: Path) -> dict[str, Any]:  # fmt: skip
    port = free_port()
    log = tmp / f"{manager}.log"
    env = {"FLEETREC_DATABASE_URL": url}
    server = ServerProcess(manager_command(manager, url, port, workers), port, log, env)
    t0 = time.monotonic()
    server.start(start_s=120)
    start_s = round(time.monotonic() - t0, 2)
    try:
        _ready(server, workers)
        _result(_wrk(server.base, clients, 2, token))  # every worker warm, its first requests
        return {
            "start_s": start_s,
            "load": _load(server, clients, seconds, token, workers),
            "kill": _fault(server, url, clients, seconds, token, workers, "kill", tmp),
            "reload": _fault(server, url, clients, seconds, token, workers, "reload", tmp),
        }
    finally:
        server.stop()


def _median(runs: list[dict[str, Any]]) -> dict[str, Any]:
    def med(phase: str, key: str) -> float | None:
        values = [r[phase][key] for r in runs if r[phase][key] is not None]
        return round(statistics.median(values), 2) if values else None

    return {
        "trials_per_s": med("load", "trials_per_s"), "p50_ms": med("load", "p50_ms"),
        "p99_ms": med("load", "p99_ms"),
        "least_connections_on_a_worker": min(
            min(r["load"]["connections_by_worker"]) for r in runs),
        **{f"{f}_{k}": med(f, k) for f in ("kill", "reload")
           for k in ("trials_per_s", "errors_seen", "p99_ms", "replaced_s", "serving_s")},
        "kill_lost": sum(r["kill"]["lost"] for r in runs),
        "reload_lost": sum(r["reload"]["lost"] for r in runs),
    }  # fmt: skip


def bench_managers(
    *, engines: tuple[str, ...] = ("postgresql", "sqlite"), repeats: int = 3,
    seconds: float = 10.0, clients: int = 64, workers: int = 2,
    pg_admin: str = "postgresql://postgres@127.0.0.1:5432/postgres",
) -> dict[str, Any]:  # fmt: skip
    """Every engine, ``repeats`` alternating runs of each manager; a JSON-ready dict."""
    results = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for engine_name in engines:
            with _database(engine_name, pg_admin, tmp) as url:
                _, token = _seeded(url, lambda conn: _robot_tokens(conn, clients))
                runs: dict[str, list[dict[str, Any]]] = {m: [] for m in MANAGERS}
                for i in range(repeats):
                    order = MANAGERS if i % 2 == 0 else MANAGERS[::-1]
                    for manager in order:
                        run = _runs(manager, url, token, clients, seconds, workers, tmp)
                        run.update(repeat=i, load_average=os.getloadavg()[0])
                        runs[manager].append(run)
                medians = {m: _median(r) for m, r in runs.items()}
                own, gun = medians["own"]["trials_per_s"], medians["gunicorn"]["trials_per_s"]
                results.append({
                    "engine": engine_name, "runs": runs, "medians": medians,
                    "gunicorn_over_own_trials_per_s": round(gun / own, 3) if own and gun else None,
                })  # fmt: skip
    return {
        "results": results,
        "settings": {"seconds": seconds, "clients": clients, "workers": workers,
                     "repeats": repeats, "library_machines": 200, "training_rooms": 1000,
                     "load_generator": "wrk (fleetrec/bench/lua/trial.lua)",
                     "cores": os.cpu_count(), "loop": "asyncio"},
    }  # fmt: skip
