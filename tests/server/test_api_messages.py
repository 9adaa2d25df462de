"""The API's small edges: messages that name the field and never an internal function, ``-0.0``
stored alike on both engines, the OpenAPI document for operators only and no Swagger UI page."""

from __future__ import annotations

import math

from sqlalchemy import select

from server.db.models import Trial
from tests.server.world import World


def test_an_unknown_strategy_names_the_strategies_not_a_function(world: World) -> None:
    r = world.client.post("/rooms", json={"room_id": "q1", "strategy": "nope"}, headers=world.op)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail.startswith("strategy: one of ")
    assert "ucb" in detail
    assert "_room_tag" not in detail
    assert "()" not in detail


def test_strategy_params_without_a_strategy_say_a_strategy_is_needed(world: World) -> None:
    body = {"room_id": "q2", "meta": {"strategy_params": {"c": 1}}}
    r = world.client.post("/rooms", json=body, headers=world.op)
    assert r.status_code == 422
    assert (
        r.json()["detail"] == "meta.strategy_params: needs a strategy: give the room's strategy too"
    )
    ok = world.client.post("/rooms", json={"room_id": "q3", "meta": {}}, headers=world.op)
    assert ok.status_code == 201


def test_a_negative_zero_coverage_is_stored_as_zero_on_both_engines(world: World) -> None:
    d = world.client.post("/recommend", json={"room_id": "r1"}, headers=world.bot).json()
    r = world.client.post(
        "/report", json={"decision_id": d["decision_id"], "coverage": -0.0},
        headers=world.bot,
    )  # fmt: skip
    assert r.status_code == 201
    assert math.copysign(1.0, r.json()["coverage"]) == 1.0
    with world.engine.connect() as conn:
        stored = conn.execute(select(Trial.coverage)).scalar_one()
    assert stored == 0.0
    assert math.copysign(1.0, stored) == 1.0


def test_the_openapi_document_is_for_operators_and_no_swagger_page_is_served(world: World) -> None:
    c = world.client
    assert c.get("/docs").status_code == 404
    assert c.get("/redoc").status_code == 404
    assert c.get("/openapi.json").status_code == 401
    assert c.get("/openapi.json", headers=world.bot).status_code == 403
    doc = c.get("/openapi.json", headers=world.op)
    assert doc.status_code == 200
    assert "/recommend" in doc.json()["paths"]
    assert "/openapi.json" not in doc.json()["paths"]
