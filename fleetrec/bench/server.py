"""The server benchmark: a full robot trial against a bare echo, side by side, on real uvicorn.

For each engine (SQLite, PostgreSQL) and number of server processes, one ``fleetrec serve`` and
one echo app run on loopback with the same uvicorn settings; a load generator (wrk, or else
``robot_client.loadtest.closed_loop`` in this process) drives 1, 16 and 64 concurrent clients
against each. A trial is
``POST /recommend`` then ``POST /report`` for the decision, each client in a room of its own,
with a library of 200 machines over 1,000 training rooms.
"""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal, TypeVar

from sqlalchemy import Connection, Engine

from fleetrec.bench import profile as bench_profile
from fleetrec.bench.cpu import cpu_meter, server_workers
from fleetrec.bench.knn import synthetic_ratings
from fleetrec.build import store
from fleetrec.live import free_port, running, serve_command, wait_healthy
from formats import stream
from server.db import copy_database, create_db_engine, upgrade
from server.services import create_token
from simulator import random_machines


def seed_synthetic(engine: Engine, rooms: int = 1000, machines: int = 200, seed: int = 0) -> None:
    """The benchmarks' world: a library of random machines and a low-rank R on bare rooms."""
    R = synthetic_ratings(stream(seed), rooms, machines)
    docs = [m.to_json(indent=None) for m in random_machines(machines, seed)]
    with engine.begin() as conn:
        store.insert_synthetic(conn, R, docs)


T = TypeVar("T")


def _seeded(url: str, make: Callable[[Connection], T]) -> T:
    """Upgrade and seed a fresh benchmark database; returns what ``make`` creates in it."""
    engine = create_db_engine(url)
    try:
        upgrade(engine)
        seed_synthetic(engine)
        with engine.begin() as conn:
            return make(conn)
    finally:
        engine.dispose()


def echo_command(port: int, workers: int, loop: str = "asyncio") -> list[str]:
    """The bare echo served as ``fleetrec serve`` serves (``server.supervisor`` with more than
    one worker: a listening socket each), so that the two sides of a ratio differ in the app
    only."""
    if workers == 1:
        return [sys.executable, "-m", "uvicorn", "server.echo:create_echo_app", "--factory",
                "--port", str(port), "--loop", loop, "--log-level", "warning",
                "--no-access-log"]  # fmt: skip
    return [sys.executable, "-m", "server.supervisor", "server.echo:create_echo_app", "--port",
            str(port), "--workers", str(workers), "--loop", loop]  # fmt: skip


def _robot_tokens(conn: Connection, n: int) -> tuple[list[str], str]:
    """A robot token for each of the rooms bench-0 .. bench-(n-1), and one for all of them."""
    rooms = [f"bench-{i}" for i in range(n)]
    one_each = [create_token(conn=conn, role="robot", room_names=[r]) for r in rooms]
    return one_each, create_token(conn=conn, role="robot", room_names=rooms)


WRK_SCRIPT = Path(__file__).with_name("lua") / "trial.lua"


def _wrk(
    base: str, mode: str, clients: int, seconds: float, token: str, rooms: int,
    round_trips: int = 1, timeout_s: float = 10.0,
) -> dict[str, Any]:  # fmt: skip
    env = {
        **os.environ,
        "FLEETREC_TOKEN": token,
        "FLEETREC_ROOMS": str(rooms),
        "FLEETREC_MODE": mode,
        "FLEETREC_NEXT": "1" if round_trips == 1 else "0",
    }
    threads = min(clients, 2)
    env["FLEETREC_THREADS"] = str(threads)
    out = subprocess.run(
        ["wrk", "-t", str(threads), "-c", str(clients), "-d", f"{max(1, round(seconds))}s",
         "--timeout", f"{max(1, round(timeout_s))}s", "-s", str(WRK_SCRIPT), base],
        capture_output=True, text=True, check=True, env=env,
    )  # fmt: skip
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("{"))
    result: dict[str, Any] = json.loads(line)
    result.update(mode=mode, clients=clients, generator="wrk")
    return result


def _load(
    base: str, mode: Literal["trial", "echo"], clients: int, seconds: float, tokens: list[str],
    round_trips: int = 1,
) -> dict[str, Any]:  # fmt: skip
    from robot_client import closed_loop

    robots = [(f"bench-{i % len(tokens)}", tokens[i % len(tokens)]) for i in range(clients)]
    return asyncio.run(closed_loop(base, mode, robots, seconds, ask_next=round_trips == 1))


def _spies(port: int, seconds: float, tmp: Path) -> list[tuple[int, Any, Path]]:
    """py-spy on each worker of the server on ``port``, for most of a load of ``seconds``."""
    return [(pid, bench_profile.record(pid, max(1.0, seconds - 1), tmp / f"spy-{pid}.txt"),
             tmp / f"spy-{pid}.txt") for pid in server_workers(port)]  # fmt: skip


@contextmanager
def _database(engine_name: str, pg_admin: str, tmp: Path) -> Iterator[str]:
    if engine_name == "sqlite":
        yield f"sqlite:///{tmp / f'bench-{uuid.uuid4().hex[:6]}.db'}"
        return
    import psycopg

    name = f"fleetrec_bench_{uuid.uuid4().hex[:8]}"
    with psycopg.connect(pg_admin, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    try:
        yield pg_admin.rsplit("/", 1)[0] + f"/{name}"
    finally:
        with psycopg.connect(pg_admin, autocommit=True) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def bench_server(
    *, seconds: float = 5.0, workers: tuple[int, ...] = (1, 2),
    clients: tuple[int, ...] = (1, 16, 64),
    engines: tuple[str, ...] = ("sqlite", "postgresql"),
    pg_admin: str = "postgresql://postgres@127.0.0.1:5432/postgres", generator: str = "auto",
    loop: str = "asyncio", round_trips: int = 1, profile: bool = False,
) -> dict[str, Any]:  # fmt: skip
    """Every (engine, workers, clients) for the trial and the echo; a JSON-ready dict.

    ``round_trips``: 1, a trial is a report that brings the next decision (``"next": true``);
    2, ``POST /recommend`` then ``POST /report`` (a client of before ``next``). ``profile``:
    py-spy samples every server worker during the trial load of the most clients
    (``fleetrec.bench.profile``), and each result says where their time went. With wrk, each
    side also gives the CPU one trial (one echo request) cost the server's processes,
    PostgreSQL's and wrk (``fleetrec.bench.cpu``): their sum bounds the rate at
    ``cores / total``.
    """
    results = []
    n_tokens = max(clients)
    use_wrk = generator == "wrk" or (generator == "auto" and shutil.which("wrk") is not None)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for engine_name in engines:
            with _database(engine_name, pg_admin, tmp) as url:
                tokens, fleet_token = _seeded(url, lambda conn: _robot_tokens(conn, n_tokens))
                for w in workers:
                    api_port, echo_port = free_port(), free_port()
                    api = serve_command(url, api_port, w, loop)
                    echo = echo_command(echo_port, w, loop)
                    with running(api, api_port, tmp / "api.log") as api_base, \
                            running(echo, echo_port, tmp / "echo.log") as echo_base:  # fmt: skip
                        for c in clients:
                            spies = _spies(api_port, seconds, tmp) if profile and c == max(
                                clients) else []  # fmt: skip
                            if use_wrk:
                                with cpu_meter(api_port) as trial_cpu:
                                    trial = _wrk(api_base, "trial", c, seconds, fleet_token, c,
                                                 round_trips)  # fmt: skip
                                with cpu_meter(echo_port) as echo_cpu:
                                    bare = _wrk(echo_base, "echo", c, seconds, fleet_token, c)
                                trial["cpu_ms_per_trial"] = trial_cpu.per(trial["trials"])
                                bare["cpu_ms_per_request"] = echo_cpu.per(bare["requests"])
                            else:
                                trial = _load(api_base, "trial", c, seconds, tokens, round_trips)
                                bare = _load(echo_base, "echo", c, seconds, tokens)
                            results.append({
                                "engine": engine_name, "workers": w, "clients": c,
                                "trial": trial, "echo": bare,
                                "trial_rate_over_echo_rps": trial["trials_per_s"] / bare["rps"]
                                if bare["rps"] else None,
                                "load_average": os.getloadavg()[0],
                            })  # fmt: skip
                            if spies:
                                results[-1]["profile"] = bench_profile.collect(spies)
    return {
        "results": results,
        "settings": {"seconds": seconds, "library_machines": 200, "training_rooms": 1000,
                     "load_generator": "wrk (fleetrec/bench/lua/trial.lua)" if use_wrk
                     else "robot_client.loadtest (httpx, one process)",
                     "cores": os.cpu_count(), "loop": loop, "round_trips": round_trips},
    }  # fmt: skip


def bench_load(
    *, engine_name: str = "postgresql", clients: int = 1000, seconds: float = 60.0,
    workers: int = 2, pg_admin: str = "postgresql://postgres@127.0.0.1:5432/postgres",
    pace_s: float = 0.0, generator: str = "python", source: str | None = None,
    profile: bool = False, console: bool = False, console_worker: bool = False,
    crawler_nice: int | None = None,
) -> dict[str, Any]:  # fmt: skip
    """``clients`` robots against ``fleetrec serve`` on a fresh database with the paper-sized
    synthetic library, or on a copy of the built database ``source`` (``server.db.copy``: a
    paper-scale one, R, its test rooms and their bank); the load's figures and the setting.

    ``generator``: ``python``, ``fleetrec loadtest`` in its own process (robots with retries and
    outboxes, each with a token of its own; it counts what is lost); ``wrk``, wrk with one
    connection per robot and room (``fleetrec/bench/lua/trial.lua``, unpaced), far lighter than the
    Python robots, whose reports acknowledged (201) are then counted against the trials stored.
    ``profile``: py-spy samples every server worker during the load (``fleetrec.bench.profile``).
    ``console``: the load runs twice, each on a server just started: the robots alone, then
    beside an operator opening every console page and image (``fleetrec.bench.crawl``); the
    result is the second, with the first's figures and the ratio of the two p99s.
    ``console_worker``: the server gives the console a worker and port of its own (``fleetrec
    serve --console-port``), where the operator opens it. ``crawler_nice``: the operator's crawl
    runs in a process of its own at this CPU niceness instead of a thread of this one (on one
    machine it shares the cores with the robots' load generator and the server, as an operator's
    browser elsewhere would not).
    """
    if generator == "wrk":
        return _load_wrk(engine_name, clients, seconds, workers, pg_admin)
    with tempfile.TemporaryDirectory() as d, _database(engine_name, pg_admin, Path(d)) as url:
        tmp = Path(d)
        operator = (
            _copied(source, url) if source is not None else _seeded(
                url, lambda conn: create_token(conn=conn, role="operator", label="bench"))
        )  # fmt: skip
        args = (url, operator, clients, seconds, workers, pace_s, tmp)
        result = _robots(*args, profile=profile, console_worker=console_worker)
        if console:
            alone = result
            result = _robots(*args, profile=profile, console=True, crawler_nice=crawler_nice,
                             console_worker=console_worker)  # fmt: skip
            result["robots_alone"] = {k: alone[k] for k in ("rps", "p50_ms", "p99_ms", "max_ms")}
            result["p99_over_alone"] = round(result["p99_ms"] / alone["p99_ms"], 3)
    result["database"] = "synthetic" if source is None else "copy of a built database"
    result["console_worker"] = console_worker
    result["crawler_nice"] = crawler_nice
    return _with_setting(result, engine_name, workers, "python")


def _robots(
    url: str, operator: str, clients: int, seconds: float, workers: int, pace_s: float,
    tmp: Path, *, profile: bool, console: bool = False, console_worker: bool = False,
    crawler_nice: int | None = None,
) -> dict[str, Any]:  # fmt: skip
    """One load of ``fleetrec loadtest`` on a server just started (and an operator crawling its
    console, with ``console``: on a worker of its own, with ``console_worker``)."""
    from fleetrec.bench.crawl import crawl, crawl_process, crawl_result

    port = free_port()
    cmd = serve_command(url, port, workers)
    console_port = free_port() if console_worker else None
    if console_port is not None:
        cmd += ["--console-port", str(console_port)]
    with running(cmd, port, tmp / "api.log") as base:
        ui = base if console_port is None else f"http://127.0.0.1:{console_port}"
        if console_port is not None:
            wait_healthy(ui, 60.0)
        spies = _spies(port, seconds, tmp) if profile else []
        stop = threading.Event()
        pool = ThreadPoolExecutor(max_workers=1)
        crawling = None
        if console and crawler_nice is not None:
            proc = crawl_process(ui, operator, nice=crawler_nice)
            crawling = pool.submit(crawl_result, proc, seconds + 120.0)
        elif console:
            crawling = pool.submit(crawl, ui, operator, stop=stop)
        out = subprocess.run(
            [sys.executable, "-m", "fleetrec.cli", "loadtest", "--server", base, "--token",
             operator, "--clients", str(clients), "--duration", str(seconds), "--pace",
             str(pace_s), "--json"],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        stop.set()
        crawled = crawling.result() if crawling is not None else None
        pool.shutdown()
        where = bench_profile.collect(spies) if spies else None
    if not out.stdout.strip():
        raise RuntimeError(f"loadtest failed: {out.stderr[-2000:]}")
    result: dict[str, Any] = json.loads(out.stdout)
    if where is not None:
        result["profile"] = where
    if crawled is not None:
        result["console"] = crawled
    return result


def _copied(source: str, url: str) -> str:
    """Copy the database ``source`` into the new one at ``url``; an operator token of it."""
    src, dst = create_db_engine(source), create_db_engine(url)
    try:
        copy_database(src, dst)
        with dst.begin() as conn:
            return create_token(conn=conn, role="operator", label="bench")
    finally:
        src.dispose()
        dst.dispose()


def _load_wrk(
    engine_name: str, clients: int, seconds: float, workers: int, pg_admin: str
) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as d, _database(engine_name, pg_admin, Path(d)) as url:
        _, fleet_token = _seeded(url, lambda conn: _robot_tokens(conn, clients))
        port = free_port()
        with running(serve_command(url, port, workers), port, Path(d) / "api.log") as base:
            out = _wrk(base, "trial", clients, seconds, fleet_token, clients, timeout_s=30.0)
        stored = _trials_stored(url)
    result = {
        "requests": out["requests"], "rps": out["rps"], "trials_per_s": out["trials_per_s"],
        "p50_ms": out["p50_ms"], "p99_ms": out["p99_ms"], "errors": out["errors"],
        "socket_errors": out["socket_errors"], "clients": clients, "seconds": out["seconds"],
        "reports_acked": out["trials"], "reports_stored": stored,
        "lost": max(0, out["trials"] - stored), "pace_s": 0.0,
    }  # fmt: skip
    return _with_setting(result, engine_name, workers, "wrk")


def _trials_stored(url: str) -> int:
    from sqlalchemy import func, select

    from server.db import Trial

    engine = create_db_engine(url)
    try:
        with engine.connect() as conn:
            return int(conn.execute(select(func.count()).select_from(Trial)).scalar_one())
    finally:
        engine.dispose()


def _with_setting(
    result: dict[str, Any], engine_name: str, workers: int, generator: str
) -> dict[str, Any]:
    result.update(engine=engine_name, workers=workers, library_machines=200,
                  training_rooms=1000, cores=os.cpu_count(), generator=generator,
                  load_average=os.getloadavg()[0])  # fmt: skip
    return result
