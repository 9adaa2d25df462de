"""Issue 11's findings 9 to 11: a 500 keeps its connection, a failing write leaves nothing, a
held SQLite lock freezes nothing."""

from __future__ import annotations

import json
import logging
import socket
import sqlite3
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import func, select

from fleetrec.live import InProcessServer, live_server
from server.app import create_app
from server.db.engine import create_db_engine, write_transaction
from server.db.migrate import upgrade
from server.db.models import Room
from server.services.rooms import create_room
from server.settings import Settings
from simulator.randmachine import random_machines
from tests.server.world import World, counts, seed

pytestmark = pytest.mark.slow  # faults under held locks and dead databases: outside the quick tier


def test_finding_9_a_500_keeps_the_connection_and_is_logged(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    url = f"sqlite:///{tmp_path / 'f9.db'}"
    engine = create_db_engine(url)
    upgrade(engine)
    engine.dispose()
    app = create_app(Settings(database_url=url))

    @app.get("/boom", include_in_schema=False)
    async def boom() -> None:
        raise RuntimeError("a bug")

    caplog.set_level(logging.ERROR, logger="fleetrec.server")
    with InProcessServer(app) as base, socket.create_connection(("127.0.0.1", int(
            base.rsplit(":", 1)[1])), timeout=10) as sock:  # fmt: skip
        stream = sock.makefile("rb")

        def get(path: str) -> tuple[int, dict[str, str], bytes]:
            sock.sendall(f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n".encode())
            status = int(stream.readline().split()[1])
            headers = {}
            while (line := stream.readline().decode().strip()) != "":
                k, v = line.split(":", 1)
                headers[k.lower()] = v.strip()
            return status, headers, stream.read(int(headers["content-length"]))

        status, headers, body = get("/boom")
        assert status == 500
        assert json.loads(body) == {"detail": "internal server error", "code": "internal"}
        assert headers.get("connection") != "close"
        status, _, body = get("/health")  # the same connection answers the next request
        assert status == 200, body
    assert any("a bug" in (r.exc_text or "") and "Traceback" in (r.exc_text or "")
               for r in caplog.records)  # fmt: skip


WRITES = [  # (route module attribute, request) - each fails after its first write
    ("create_room", ("POST", "/rooms", {"room_id": "f10"})),
    ("create_room", ("POST", "/rooms", {"room_id": "f10", "strategy": "ucb"})),
    ("set_strategy", ("PUT", "/rooms/r1/strategy", {"strategy": "ucb", "params": {"c": 0.5}})),
    ("create_machine", ("POST", "/machines", {"name": "m-f10"})),
    ("create_token_row", ("POST", "/tokens", {"role": "robot", "room_ids": ["t-a", "t-b"]})),
]


@pytest.mark.parametrize(("service", "request_"), WRITES)
def test_finding_10_a_failing_write_leaves_nothing_behind(
    world: World, monkeypatch: pytest.MonkeyPatch, service: str, request_: tuple[str, str, Any]
) -> None:
    import server.routes.operators as routes

    w = world
    method, path, body = request_
    if path == "/machines":
        body = {**body, "machine": random_machines(1, seed=9)[0].to_json_dict()}
    real = getattr(routes, service)

    def fails_after_writing(**kw: Any) -> Any:
        real(**kw)
        raise RuntimeError("after the write")

    monkeypatch.setattr(routes, service, fails_after_writing)
    with w.engine.connect() as conn:
        meta_before = conn.execute(select(Room.strategy, Room.meta).where(Room.name == "r1")).one()
    before = counts(w)
    r = w.client.request(method, path, json=body, headers=w.op)
    assert r.status_code == 500
    assert r.json()["code"] == "internal"
    assert counts(w) == before
    with w.engine.connect() as conn:
        assert conn.execute(select(Room.strategy, Room.meta).where(Room.name == "r1")).one() == (
            meta_before
        )
    monkeypatch.undo()
    assert w.client.request(method, path, json=body, headers=w.op).status_code in (200, 201)


def test_finding_10_savepoints_are_part_of_their_transaction(db_url: str) -> None:
    engine = create_db_engine(db_url)
    upgrade(engine)

    def fail_after(begin: Any, name: str) -> None:
        with begin as conn:
            create_room(conn=conn, name=name)  # inside a SAVEPOINT
            raise RuntimeError

    with pytest.raises(RuntimeError):
        fail_after(write_transaction(engine), "f10")
    with pytest.raises(RuntimeError):
        fail_after(engine.begin(), "f10b")
    with engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(Room)).scalar_one() == 0
    engine.dispose()


@pytest.fixture
def sqlite_served(tmp_path: Path) -> Iterator[tuple[str, str, Path]]:
    path = tmp_path / "f11.db"
    url = f"sqlite:///{path}"
    token = seed(url, robot_rooms=["r1"]).robot
    with live_server(url, tmp_path / "server.log", FLEETREC_LOCK_TIMEOUT_S="1") as base:
        yield base, token, path


def test_finding_11_a_held_sqlite_lock_freezes_nothing(
    sqlite_served: tuple[str, str, Path],
) -> None:
    base, token, path = sqlite_served
    headers = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=base, timeout=30) as client:
        assert client.post("/recommend", json={"room_id": "r1"}, headers=headers).status_code == 200
        held = threading.Event()
        release = threading.Event()

        def hold() -> None:
            lock = sqlite3.connect(path, isolation_level=None)
            lock.execute("BEGIN IMMEDIATE")
            held.set()
            release.wait(20)
            lock.execute("ROLLBACK")
            lock.close()

        holder = threading.Thread(target=hold)
        holder.start()
        held.wait(10)
        try:
            out: dict[str, Any] = {}

            def write() -> None:
                t0 = time.monotonic()
                r = client.post("/recommend", json={"room_id": "r1"}, headers=headers)
                out["write"] = (r, time.monotonic() - t0)

            writer = threading.Thread(target=write)
            writer.start()
            time.sleep(0.2)  # the write is waiting for the lock now
            for path_ in ("/health", "/machines/1", "/health"):
                t0 = time.monotonic()
                r = client.get(path_, headers=headers)
                assert r.status_code == 200, r.text
                assert time.monotonic() - t0 < 0.75, path_  # well inside the write's wait
            writer.join(30)
            r, seconds = out["write"]
            assert r.status_code == 503, r.text
            assert r.json()["code"] == "unavailable"
            assert r.headers["Retry-After"] == "1"
            assert seconds < 5  # bounded: about the lock timeout (1 s here)
        finally:
            release.set()
            holder.join()
        assert client.post("/recommend", json={"room_id": "r1"}, headers=headers).status_code == 200
