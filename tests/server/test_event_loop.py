"""No synchronous database call on the event loop: the robots' hot path uses the asyncio engine.

Every statement of every engine passes a listener that notes which driver ran it and whether it
ran on a thread with a running event loop. A statement of a synchronous driver (sqlite3,
psycopg) on such a thread blocks the loop; the hot path (``/recommend``, ``/report``,
``/machines/{id}``) must run none at all, on the loop or off it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import Engine, event, text

from server.app import create_app
from server.deps import StateDep
from server.settings import Settings
from tests.server.world import Tokens


@dataclass
class Statements:
    """Statements seen, by kind of driver, and those of a synchronous one on an event loop."""

    sync: int = 0
    asyncio: int = 0
    on_the_loop: list[str] = field(default_factory=list)

    def __call__(self, conn: Any, _cursor: Any, statement: str, *_: Any) -> None:
        if conn.dialect.is_async:
            self.asyncio += 1
            return
        self.sync += 1
        try:
            asyncio.get_running_loop()
        except RuntimeError:
            return  # a worker thread: it blocks nothing but itself
        self.on_the_loop.append(statement.split()[0])


@pytest.fixture
def statements() -> Iterator[Statements]:
    seen = Statements()
    event.listen(Engine, "before_cursor_execute", seen)
    yield seen
    event.remove(Engine, "before_cursor_execute", seen)


def test_the_hot_path_runs_no_synchronous_statement(
    db_url: str, seeded: Tokens, statements: Statements
) -> None:
    settings = Settings(database_url=db_url, library_ttl_s=3600.0)
    bot = {"Authorization": f"Bearer {seeded.robot}"}
    with TestClient(create_app(settings)) as client:
        d = client.post("/recommend", json={"room_id": "r1"}, headers=bot).json()  # token cached
        before = statements.sync, statements.asyncio
        for t in range(5):
            r = client.post("/report", json={"decision_id": d["decision_id"], "coverage": 0.3,
                                             "next": True}, headers=bot)  # fmt: skip
            assert r.status_code == 201, r.text
            assert client.get(f"/machines/{d['machine_id']}", headers=bot).status_code == 200
            d = r.json()["next"]
            assert d["trial"] == t + 2
            assert client.post("/recommend", json={"room_id": "r2"}, headers=bot).status_code == 200
        assert statements.sync == before[0]  # none: not on the loop, not on a thread
        assert statements.asyncio > before[1]
    assert statements.on_the_loop == []


def test_a_synchronous_statement_on_the_loop_is_caught(
    db_url: str, seeded: Tokens, statements: Statements
) -> None:
    app = create_app(Settings(database_url=db_url, library_ttl_s=3600.0))

    @app.get("/blocking", include_in_schema=False)
    async def blocking(state: StateDep) -> dict[str, int]:
        with state.engine.connect() as conn:  # the mistake this test is there to catch
            return {"one": int(conn.execute(text("SELECT 1")).scalar_one())}

    with TestClient(app) as client:
        assert client.get("/blocking").json() == {"one": 1}
    assert statements.on_the_loop[-1:] == ["SELECT"]  # (after SQLite's BEGIN)
