"""Faults against a real uvicorn on loopback: the server killed with kill -9 in the middle of a
fleet run and started again; one of its workers killed, then a reload; the suite's own
PostgreSQL restarted under load. The robots finish,
and every report the server acknowledged is stored exactly once."""

from __future__ import annotations

import asyncio
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest
from sqlalchemy import select

from fleetrec.bench.cpu import server_workers
from fleetrec.live import ServerProcess, free_port, serve_command
from robot_client.fleet import FleetResult, generated_rooms, run_fleet
from robot_client.retry import RetryPolicy
from robot_client.sim import SimPool
from server.db.engine import create_db_engine
from server.db.models import Trial
from simulator.settings import SimSettings
from tests.databases import new_pg_database
from tests.pgserver import ThrowawayPostgres
from tests.server.aggregates import aggregate_mismatches
from tests.server.world import seed

pytestmark = pytest.mark.slow  # a system test: outside the quick tier

QUICK = SimSettings(duration_s=20.0)
PATIENT = RetryPolicy(base_s=0.02, cap_s=0.5, give_up_s=120.0)


class FleetInBackground:
    """A fleet run on a thread of its own, counting the reports acknowledged so far."""

    def __init__(self, base: str, operator: str, robots: int, trials: int, state: Path) -> None:
        self.acked = 0
        self.result: FleetResult | None = None
        self.error: BaseException | None = None
        rooms = generated_rooms(robots, seed=11, prefix="fault")

        def count(*_: object) -> None:
            self.acked += 1

        async def go() -> FleetResult:
            with SimPool(QUICK, workers=0) as sim:
                async with httpx.AsyncClient(base_url=base, timeout=30) as http:
                    return await run_fleet(
                        http, operator, rooms, trials, sim=sim, state_dir=state,
                        concurrency=robots, retry=PATIENT, on_trial=count,
                    )  # fmt: skip

        def main() -> None:
            try:
                self.result = asyncio.run(go())
            except BaseException as exc:
                self.error = exc

        self.thread = threading.Thread(target=main, daemon=True)
        self.thread.start()

    def wait_for(self, acked: int, timeout_s: float = 120) -> None:
        """Until ``acked`` reports were acknowledged."""
        deadline = time.monotonic() + timeout_s
        while self.acked < acked:
            assert self.error is None, self.error
            assert time.monotonic() < deadline, f"only {self.acked} reports in {timeout_s} s"
            time.sleep(0.02)

    def finish(self, timeout_s: float = 180) -> FleetResult:
        """The fleet's result, once it has finished."""
        self.thread.join(timeout_s)
        assert not self.thread.is_alive(), "the fleet did not finish"
        if self.error is not None:
            raise self.error
        assert self.result is not None
        return self.result


def stored(db_url: str) -> list[str]:
    """The decision ids of the stored trials."""
    engine = create_db_engine(db_url)
    try:
        with engine.connect() as conn:
            return sorted(str(d) for d in conn.execute(select(Trial.decision_id)).scalars())
    finally:
        engine.dispose()


def assert_aggregates_exact(db_url: str) -> None:
    """The per (room, machine) aggregates equal a full recount of the stored trials."""
    engine = create_db_engine(db_url)
    try:
        assert aggregate_mismatches(engine) == []
    finally:
        engine.dispose()


def two_workers(db_url: str, log: Path) -> ServerProcess:
    """``fleetrec serve --workers 2`` of ``db_url`` on a free port (not started)."""
    port = free_port()
    return ServerProcess(serve_command(db_url, port, workers=2), port, log)


def run_with_fault(
    db_url: str,
    tmp_path: Path,
    robots: int,
    trials: int,
    after: int,
    fault: Callable[[ServerProcess, FleetInBackground], None],
) -> tuple[int, FleetResult]:
    """A fleet of ``robots`` rooms x ``trials`` against two workers of ``db_url``, ``fault`` done
    once ``after`` reports are acknowledged: (the reports acknowledged right after it, the
    result). Every report is acknowledged in the end, each stored once, aggregates exact."""
    operator = seed(db_url).operator
    server = two_workers(db_url, tmp_path / "server.log")
    base = server.start()
    try:
        fleet = FleetInBackground(base, operator, robots, trials, state=tmp_path / "fleet")
        fleet.wait_for(after)
        fault(server, fleet)
        during = fleet.acked
        result = fleet.finish()
    finally:
        server.stop()
    assert result.acked == robots * trials
    assert result.retries > 0  # the robots met the fault
    assert [r.trials for r in result.rooms] == [trials] * robots
    assert stored(db_url) == sorted(result.acked_ids)  # every acknowledged report, each once
    assert_aggregates_exact(db_url)
    return during, result


def test_the_server_killed_mid_run_and_restarted_loses_no_report(
    db_url: str, tmp_path: Path
) -> None:
    def kill_and_restart(server: ServerProcess, fleet: FleetInBackground) -> None:
        server.kill()  # kill -9, in the middle of the robots' requests
        assert fleet.acked < 80
        time.sleep(1.0)  # robots meet refused connections meanwhile
        server.start()

    run_with_fault(db_url, tmp_path, robots=4, trials=20, after=8, fault=kill_and_restart)


def test_a_worker_killed_and_a_reload_under_load_lose_no_report(
    db_url: str, tmp_path: Path
) -> None:
    """One of the two workers killed with kill -9 mid-run, later a reload (SIGHUP): the robots
    finish, every acknowledged report stored once."""
    operator = seed(db_url).operator
    server = two_workers(db_url, tmp_path / "server.log")
    base = server.start()
    try:
        _wait(lambda: len(server_workers(server.port)) == 2)
        first = server_workers(server.port)
        fleet = FleetInBackground(base, operator, robots=4, trials=20, state=tmp_path / "fleet")
        fleet.wait_for(8)
        os.kill(first[0], signal.SIGKILL)
        fleet.wait_for(30)
        assert fleet.acked < 80
        _wait(lambda: len(server_workers(server.port)) == 2)
        assert server.proc is not None
        os.kill(server.proc.pid, signal.SIGHUP)  # each worker replaced in turn
        result = fleet.finish()
        _wait(lambda: not set(server_workers(server.port)) & set(first))
    finally:
        server.stop()
    assert result.acked == 80
    assert [r.trials for r in result.rooms] == [20, 20, 20, 20]
    assert stored(db_url) == sorted(result.acked_ids)
    assert_aggregates_exact(db_url)


def _wait(done: Callable[[], bool], seconds: float = 60) -> None:
    deadline = time.monotonic() + seconds
    while not done():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def test_postgresql_restarted_under_load_loses_no_report(
    own_pg: ThrowawayPostgres, tmp_path: Path
) -> None:
    """The suite's own server for this test alone, restarted in immediate mode mid-run."""
    pg_url = new_pg_database(own_pg.url)
    during, _ = run_with_fault(
        pg_url, tmp_path, robots=6, trials=25, after=20,
        fault=lambda *_: own_pg.restart_immediately(),  # the server processes die as in a crash
    )  # fmt: skip
    assert during < 150  # the restart came in the middle of the run
