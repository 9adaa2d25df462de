"""Every write waits for the database at most ``FLEETREC_LOCK_TIMEOUT_S``, whatever holds the lock
and however many writes queue behind it, on both engines; what was acknowledged stays stored."""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

import httpx
import psycopg
import pytest
from sqlalchemy import func, select
from sqlalchemy.engine import make_url

from fleetrec.live import InProcessServer
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.models import Trial
from server.settings import Settings
from tests.server.world import seed

pytestmark = pytest.mark.slow  # a lock held for seconds

TIMEOUT_S = 2.0
HOLD_S = 6.0
SLACK_S = 0.9
"""What an answer may take past the timeout (a loaded machine's scheduling, the answer's trip)."""


@contextmanager
def _held_lock(db_url: str) -> Iterator[None]:
    """Another client holds the write lock (SQLite) or the written tables (PostgreSQL) for
    ``HOLD_S`` seconds, as a long transaction of someone else's would."""
    held, done = threading.Event(), threading.Event()

    def sqlite_hold() -> None:
        lock = sqlite3.connect(str(make_url(db_url).database), isolation_level=None)
        lock.execute("BEGIN IMMEDIATE")
        held.set()
        done.wait(HOLD_S)
        lock.execute("ROLLBACK")
        lock.close()

    def postgres_hold() -> None:
        dsn = make_url(db_url).set(drivername="postgresql").render_as_string(hide_password=False)
        with psycopg.connect(dsn) as conn:
            conn.execute("LOCK TABLE trials, decisions, tokens, audit IN EXCLUSIVE MODE")
            held.set()
            done.wait(HOLD_S)
            conn.rollback()

    holder = threading.Thread(target=sqlite_hold if db_url.startswith("sqlite") else postgres_hold)
    holder.start()
    assert held.wait(10)
    try:
        yield
    finally:
        done.set()
        holder.join()


def test_queued_writes_are_answered_within_the_lock_timeout(db_url: str) -> None:
    tokens = seed(db_url, robot_rooms=["r1"])
    robot = {"Authorization": f"Bearer {tokens.robot}"}
    op = {"Authorization": f"Bearer {tokens.operator}"}
    settings = Settings(database_url=db_url, library_ttl_s=0.0, lock_timeout_s=TIMEOUT_S)
    server = InProcessServer(create_app(settings))
    with server as base, httpx.Client(base_url=base, timeout=30) as client:
        first = client.post("/recommend", json={"room_id": "r1"}, headers=robot).json()
        report = {"decision_id": first["decision_id"], "coverage": 0.4, "next": True}
        calls: list[tuple[float, Callable[[], httpx.Response]]] = [
            (0.0, lambda: client.post("/recommend", json={"room_id": "r1"}, headers=robot)),
            (0.4, lambda: client.post("/report", json=report, headers=robot)),
            (0.8, lambda: client.post("/recommend", json={"room_id": "r1"}, headers=robot)),
            (0.4, lambda: client.post("/tokens", json={"role": "operator"}, headers=op)),
            (0.8, lambda: client.post("/tokens", json={"role": "operator"}, headers=op)),
        ]

        def timed(at: float, call: Callable[[], httpx.Response]) -> tuple[int, float]:
            time.sleep(at)
            t0 = time.monotonic()
            r = call()
            return r.status_code, time.monotonic() - t0

        with _held_lock(db_url), ThreadPoolExecutor(len(calls)) as pool:
            answers = list(pool.map(lambda c: timed(*c), calls))
        assert [status for status, _ in answers] == [503] * len(calls)
        slow = [seconds for _, seconds in answers if seconds > TIMEOUT_S + SLACK_S]
        assert slow == [], answers

        # the lock is free again: the report, retried, is stored once
        again = client.post("/report", json=report, headers=robot)
        assert again.status_code in (200, 201)
        assert client.post("/report", json=report, headers=robot).status_code == 200
    engine = create_db_engine(db_url)
    with engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(Trial)).scalar_one() == 1
    engine.dispose()
