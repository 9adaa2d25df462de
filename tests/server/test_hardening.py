"""Issue 11's findings, each as the audit sent it: refused before SQL, and nothing left behind."""

from __future__ import annotations

import json
import logging
import math
import socket
import sqlite3
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import quote

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select, update

from fleetrec.live import InProcessServer, live_server
from formats.machine import MAX_TRANSITIONS, json_schema, machine_problems
from server.app import create_app
from server.db.engine import create_db_engine, write_transaction
from server.db.migrate import upgrade
from server.db.models import Machine, Room, Token, TokenRoom, Trial
from server.services.rooms import create_room
from server.settings import Settings
from simulator.randmachine import random_machines
from tests.server.world import Tokens, World, seed

TABLES = (Room, Machine, Token, TokenRoom, Trial)


def counts(w: World) -> dict[str, int]:
    """Rows of every table a request could write."""
    with w.engine.connect() as conn:
        return {
            t.__tablename__: int(conn.execute(select(func.count()).select_from(t)).scalar_one())
            for t in TABLES
        }


def refused(w: World, method: str, path: str, status: int = 422, **kw: Any) -> httpx.Response:
    r: httpx.Response = w.client.request(method, path, **kw)
    assert r.status_code == status, (method, path, kw, r.text)
    assert set(r.json()) == {"detail", "code"}, r.text
    return r


def decide(w: World, room: str = "r1") -> str:
    r = w.client.post("/recommend", json={"room_id": room}, headers=w.bot)
    assert r.status_code == 200, r.text
    return str(r.json()["decision_id"])


def test_finding_2_control_characters_are_refused_before_sql(world: World) -> None:
    w = world
    before = counts(w)
    decision = decide(w)
    for body in (
        {"decision_id": "abc\u0000def", "coverage": 0.5},
        {"decision_id": decision, "coverage": 0.5} | {"decision_id": decision + "\u0007"},
        {"room_id": "r1", "machine_id": 1, "coverage": 0.5, "report_id": "a\u0000b"},
        {"room_id": "r1", "machine_id": 1, "coverage": 0.5, "report_id": "a\u0085b"},
    ):
        refused(w, "POST", "/report", json=body, headers=w.bot)
    for path in ("/rooms/a%00b", "/rooms/a%00b/predictions"):
        refused(w, "GET", path, headers=w.bot)
        refused(w, "GET", path, headers=w.op)
    refused(w, "POST", "/tokens", json={"role": "operator", "label": "a\u0000"}, headers=w.op)
    refused(w, "POST", "/tokens", json={"role": "robot", "room_ids": ["a\u0000"]}, headers=w.op)
    refused(w, "GET", "/rooms?split=%00", headers=w.op)
    refused(w, "GET", "/ratings?room_id=%00", headers=w.op)
    refused(w, "POST", "/recommend", json={"room_id": "r1\u0000"}, headers=w.bot)
    after = counts(w)
    assert after == before  # the decision is not a counted table; nothing else was written


@pytest.mark.parametrize(
    "room_id", ["x" * 129, "x" * 5000, "", "küche-🤖", "a'; DROP TABLE tokens;--", " r1", "r1\n"]
)
def test_finding_3_token_room_ids_are_room_ids(world: World, room_id: str) -> None:
    before = counts(world)
    body = {"role": "robot", "room_ids": ["ok-room", room_id]}
    refused(world, "POST", "/tokens", json=body, headers=world.op)
    assert counts(world) == before
    if room_id:  # the same id in a path: 422 (not a room id) or 404 (there is no such room)
        for path in (f"/rooms/{quote(room_id)}", f"/rooms/{quote(room_id)}/predictions"):
            assert world.client.get(path, headers=world.op).status_code in (404, 422)


def test_finding_4_room_strategy_params_are_validated_like_put(world: World) -> None:
    w = world
    before = counts(w)
    for body in (
        {"room_id": "x", "meta": {"strategy_params": {"c": -5}}},
        {"room_id": "x", "strategy": "neo", "meta": {"strategy_params": {"c": -5}}},
        {"room_id": "x", "strategy": "neo", "meta": {"strategy_params": {"bogus": 1}}},
        {"room_id": "x", "strategy": "neo", "meta": {"strategy_params": "abc"}},
        {"room_id": "x", "meta": {"strategy_params": "abc"}},
        {"room_id": "x", "strategy": "magic"},
        {"room_id": "x", "meta": {"other": 1}},
    ):
        refused(w, "POST", "/rooms", json=body, headers=w.op)
    for put in ({"strategy": "neo", "params": {"c": -5}}, {"strategy": "neo", "params": "abc"},
                {"strategy": "neo", "params": {"bogus": 1}}, {"strategy": "magic"}):  # fmt: skip
        refused(w, "PUT", "/rooms/r1/strategy", json=put, headers=w.op)
    assert counts(w) == before
    ok = w.client.post(
        "/rooms", json={"room_id": "x", "strategy": "ucb", "meta": {"strategy_params": {"c": 0.2}}},
        headers=w.op,
    )  # fmt: skip
    assert ok.status_code == 201, ok.text
    assert ok.json()["strategy"] == "ucb"
    # a stored strategy or parameters that are invalid (written before validation): no 500
    stored = [("neo", {"strategy_params": {"c": -5}}), ("neo", {"strategy_params": "abc"}),
              ("magic", {}), ("ucb", {"strategy_params": {"bogus": 1}})]  # fmt: skip
    for strategy, meta in stored:
        with w.engine.begin() as conn:
            conn.execute(
                update(Room)
                .where(Room.name == "r1")
                .values(strategy=strategy, meta=json.dumps(meta))
            )
        assert w.client.post("/recommend", json={"room_id": "r1"}, headers=w.bot).status_code == 200
        assert w.client.get("/rooms/r1", headers=w.bot).status_code == 200
        assert w.client.get("/rooms/r1/predictions", headers=w.bot).status_code == 200
        assert w.client.get("/rooms?split=fleet", headers=w.op).status_code == 200


def test_finding_5_numbers_are_json_numbers(world: World) -> None:
    w = world
    decision = decide(w)
    before = counts(w)
    for coverage in ("0.5", " 0.25 ", "1e-1", True, False, None, [0.5], {"v": 0.5}):
        refused(w, "POST", "/report", json={"decision_id": decision, "coverage": coverage},
                headers=w.bot)  # fmt: skip
    for machine_id in ("1", True, 1.5):
        body = {"room_id": "r1", "machine_id": machine_id, "coverage": 0.5, "report_id": "n"}
        refused(w, "POST", "/report", json=body, headers=w.bot)
    refused(w, "PUT", "/rooms/r1/strategy", json={"strategy": "ucb", "params": {"c": "0.1"}},
            headers=w.op)  # fmt: skip
    refused(w, "PUT", "/rooms/r1/strategy", json={"strategy": "ucb", "params": {"c": True}},
            headers=w.op)  # fmt: skip
    assert counts(w) == before
    ok = w.client.post("/report", json={"decision_id": decision, "coverage": 1}, headers=w.bot)
    assert ok.status_code == 201  # an integer is a JSON number
    assert ok.json()["coverage"] == 1.0


def test_finding_6_nan_is_refused_and_never_served(world: World) -> None:
    w = world
    doc = random_machines(1, seed=9)[0].to_json_dict()
    before = counts(w)
    text = json.dumps({"name": "nan-1", "machine": doc})
    for bad in ("NaN", "Infinity", "-Infinity"):
        where = (
            text.replace('"seconds": ', f'"seconds": {bad}, "x": ', 1) if doc["timers"] else text
        )
        state = json.dumps(doc["states"][0]["instruction"])
        for body in (where, text.replace(state, state.replace("}", f', "z": {bad}}}'), 1)):
            refused(w, "POST", "/machines", content=body.encode(),
                    headers={**w.op, "content-type": "application/json"})  # fmt: skip
        raw = f'{{"decision_id": "x", "coverage": {bad}}}'.encode()
        refused(w, "POST", "/report", content=raw,
                headers={**w.bot, "content-type": "application/json"})  # fmt: skip
    assert counts(w) == before
    for key in ("v", "w"):
        ins = {"kind": "drive", "v": 0.5, "w": 0.1, key: math.nan}
        assert machine_problems({**doc, "states": [{"name": "s", "instruction": ins}],
                                 "initial": "s", "transitions": []})  # fmt: skip
    spiral = {"name": "s", "instruction": {"kind": "spiral", "v0": math.nan}}
    assert machine_problems({"states": [spiral], "initial": "s"})
    timer = {"name": "t", "seconds": math.nan}
    assert machine_problems({"states": [spiral | {"instruction": {"kind": "spiral", "v0": 1}}],
                             "initial": "s", "timers": [timer]})  # fmt: skip
    # a document stored with a NaN (before this fix) is never served as non-standard JSON
    with w.engine.begin() as conn:
        conn.execute(update(Machine).where(Machine.id == 1).values(
            doc=json.dumps({**doc, "timers": [{"name": "t", "seconds": math.nan}]})))  # fmt: skip
    r = w.client.get("/machines/1", headers=w.bot)
    assert "NaN" not in r.text
    assert r.status_code == 500
    assert set(r.json()) == {"detail", "code"}


def test_finding_7_bodies_and_documents_have_size_limits(db_url: str, seeded: Tokens) -> None:
    engine = create_db_engine(db_url)
    op = seeded.headers(seeded.operator)
    settings = Settings(database_url=db_url, max_body_bytes=64 * 1024)
    assert Settings().max_body_bytes == 1_048_576
    doc = random_machines(1, seed=9)[0].to_json_dict()
    first = doc["states"][0]["name"]
    many = [{"from": first, "on": "collision", "to": [first]}] * (MAX_TRANSITIONS + 1)
    with TestClient(create_app(settings)) as client:
        big = {"name": "big", "machine": {**doc, "transitions": many * 20}}
        r = client.post("/machines", json=big, headers=op)
        assert r.status_code == 413, r.text
        assert r.json()["code"] == "too_large"
        r = client.post("/machines", json={"name": "many", "machine": {**doc, "transitions": many}},
                        headers=op)  # fmt: skip
        assert r.status_code == 422, r.text
        assert "transitions" in r.json()["detail"]
        chunks = (b"x" * 1024 for _ in range(100))  # no Content-Length: counted as it comes
        r = client.post(
            "/report", content=chunks, headers={**op, "content-type": "application/json"}
        )
        assert r.status_code == 413, r.text
        assert set(r.json()) == {"detail", "code"}
    with engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(Machine).where(
            Machine.in_library.is_(False))).scalar_one() == 0  # fmt: skip
    engine.dispose()
    schema = json_schema()
    assert schema["properties"]["states"]["maxItems"] == 64
    assert schema["properties"]["timers"]["maxItems"] == 16
    assert schema["properties"]["transitions"]["maxItems"] == MAX_TRANSITIONS
    assert schema["$defs"]["Transition"]["properties"]["to"]["maxItems"] == 64


def test_finding_8_robots_learn_nothing_of_other_rooms(world: World) -> None:
    w = world
    assert w.client.post("/rooms", json={"room_id": "r3"}, headers=w.op).status_code == 201
    cases: tuple[list[tuple[str, str, dict[str, Any]]], ...] = (
        [("GET", "/rooms/r3", {}), ("GET", "/rooms/nowhere", {})],
        [("GET", "/rooms/r3/predictions", {}), ("GET", "/rooms/nowhere/predictions", {})],
        [("POST", "/recommend", {"json": {"room_id": "r3"}}),
         ("POST", "/recommend", {"json": {"room_id": "nowhere"}})],
        [("POST", "/report", {"json": {"room_id": "r3", "machine_id": 1, "coverage": 0.5,
                                        "report_id": "a"}}),
         ("POST", "/report", {"json": {"room_id": "nowhere", "machine_id": 1, "coverage": 0.5,
                                        "report_id": "a"}})],
    )  # fmt: skip
    for requests in cases:
        answers = [w.client.request(m, p, headers=w.bot, **kw) for m, p, kw in requests]
        assert len({(a.status_code, a.text) for a in answers}) == 1, requests
        assert answers[0].status_code == 403
    assert w.client.get("/rooms/nowhere", headers=w.op).status_code == 404  # operators may know
    assert w.client.get("/rooms/r3", headers=w.op).status_code == 200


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


def test_the_api_states_each_strategys_parameters_as_the_strategy_checks_them() -> None:
    from dataclasses import fields

    from pydantic import ValidationError

    from server.recommend.strategies import STRATEGIES
    from server.schemas import PARAMS

    for name, cls in STRATEGIES.items():
        own = {f.name for f in fields(cls.params_type)}
        assert set(PARAMS[name].model_fields) == own, name
        for field in own:
            for value in (-1.0, -1e-9, 0.0, 1e-9, 0.5, 1.0, 1.5, 1e6):
                try:
                    PARAMS[name].model_validate({field: value})
                    api = True
                except ValidationError:
                    api = False
                try:
                    cls.params_type(**{field: value})
                    strategy = True
                except ValueError:
                    strategy = False
                assert api == strategy, (name, field, value)
