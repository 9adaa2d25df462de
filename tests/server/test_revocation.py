"""A revoked token stops working at once, in every server process, cache or no cache."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from recommend.config import RecommenderConfig
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.models import Trial
from server.settings import Settings
from tests.server.world import Tokens


def _bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


@pytest.fixture
def two_servers(db_url: str, seeded: Tokens) -> Iterator[tuple[TestClient, TestClient]]:
    """Two app instances on one database, each with its own 30-second token cache: two server
    processes of a deployment."""
    settings = Settings(
        database_url=db_url, library_ttl_s=0.0, token_cache_s=30.0,
        recommender=RecommenderConfig(fleet_join_min=3),
    )  # fmt: skip
    with TestClient(create_app(settings)) as a, TestClient(create_app(settings)) as b:
        yield a, b


def _trials(db_url: str) -> int:
    engine = create_db_engine(db_url)
    with engine.connect() as conn:
        n = int(conn.execute(select(func.count()).select_from(Trial)).scalar_one())
    engine.dispose()
    return n


def test_a_token_revoked_on_one_server_is_refused_by_the_other_at_once(
    two_servers: tuple[TestClient, TestClient], seeded: Tokens, db_url: str
) -> None:
    a, b = two_servers
    op = _bearer(seeded.operator)
    robot = a.post("/tokens", json={"role": "robot", "room_ids": ["r1"]}, headers=op).json()
    other_op = a.post("/tokens", json={"role": "operator", "label": "ops-2"}, headers=op).json()
    bot, ops2 = _bearer(robot["token"]), _bearer(other_op["token"])
    decision = b.post("/recommend", json={"room_id": "r1"}, headers=bot)  # cached by b now
    assert decision.status_code == 200
    assert b.get("/stats", headers=ops2).status_code == 200
    report = {"decision_id": decision.json()["decision_id"], "coverage": 0.5, "next": True}

    for token in (robot, other_op):
        assert a.delete(f"/tokens/{token['token_id']}", headers=op).status_code == 200
    stored = _trials(db_url)

    refused = [
        b.post("/recommend", json={"room_id": "r1"}, headers=bot),
        b.post("/report", json=report, headers=bot),
        b.get("/machines/1", headers=bot),
        b.get("/stats", headers=ops2),
        b.post("/tokens", json={"role": "operator", "label": "sneaky"}, headers=ops2),
    ]
    assert [r.status_code for r in refused] == [401] * len(refused)
    assert all(r.json()["detail"] == "unknown or revoked token" for r in refused)
    assert _trials(db_url) == stored  # the refused report stored nothing
    # the tokens that were not revoked go on working on both servers
    assert (
        b.post("/recommend", json={"room_id": "r1"}, headers=_bearer(seeded.robot)).status_code
        == 200
    )
    assert b.get("/stats", headers=op).status_code == 200
