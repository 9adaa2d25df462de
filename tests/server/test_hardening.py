"""Issue 11's findings, each as the audit sent it: refused before SQL, and nothing left behind."""

from __future__ import annotations

import json
import math
from typing import Any
from urllib.parse import quote

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select, update

from formats.machine import MAX_TRANSITIONS, json_schema, machine_problems
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.models import Machine, Room
from server.settings import Settings
from simulator.randmachine import random_machines
from tests.server.world import Tokens, World, counts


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


def test_the_api_states_each_strategys_parameters_as_the_strategy_checks_them() -> None:
    from dataclasses import fields

    from pydantic import ValidationError

    from recommend.strategies import STRATEGIES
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
