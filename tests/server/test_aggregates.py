"""``room_machine_stats``: kept by a trigger in the transaction of every trial, equal to a
recount, backfilled by the migration, and no valid coverage breaks the arithmetic."""

from __future__ import annotations

import pytest
from sqlalchemy import insert, select

from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.db.models import Machine, Room, RoomMachineStats, Trial
from tests.server.aggregates import aggregate_mismatches
from tests.server.world import World

EXTREMES = (0.0, -0.0, 5e-324, 1e-200, 1e-160, 1.0)
"""Valid coverages at the edges of float8: once, 1e-200 broke every later read on PostgreSQL."""


def test_extreme_coverages_are_stored_and_every_later_read_answers(world: World) -> None:
    for i, cov in enumerate(EXTREMES):
        d = world.client.post("/recommend", json={"room_id": "r1"}, headers=world.bot)
        assert d.status_code == 200, d.text
        r = world.client.post(
            "/report", json={"decision_id": d.json()["decision_id"], "coverage": cov},
            headers=world.bot,
        )  # fmt: skip
        assert r.status_code == 201, (cov, r.text)
        own = world.client.post(
            "/report",
            json={"room_id": "r1", "machine_id": 1 + i % 3, "coverage": cov, "report_id": f"x{i}"},
            headers=world.bot,
        )
        assert own.status_code == 201, (cov, own.text)
    for path in ("/rooms/r1", "/rooms/r1/predictions", "/rooms?split=fleet", "/stats"):
        assert world.client.get(path, headers=world.op).status_code == 200, path
    assert (
        world.client.post("/recommend", json={"room_id": "r1"}, headers=world.bot).status_code
        == 200
    )
    assert aggregate_mismatches(world.engine) == []
    room = world.client.get("/rooms/r1", headers=world.op).json()
    assert room["trials"] == 2 * len(EXTREMES)
    assert sum(m["count"] for m in room["machines"]) == 2 * len(EXTREMES)


@pytest.mark.slow
def test_aggregates_follow_every_trial(world: World) -> None:
    for i in range(30):
        d = world.client.post("/recommend", json={"room_id": "r2"}, headers=world.bot).json()
        cov = 0.1 + 0.02 * (i % 9)
        r = world.client.post(
            "/report", json={"decision_id": d["decision_id"], "coverage": cov}, headers=world.bot
        )
        assert r.status_code == 201
        again = world.client.post(  # a repeat is stored once: the aggregates count it once
            "/report", json={"decision_id": d["decision_id"], "coverage": cov}, headers=world.bot
        )
        assert again.status_code == 200
    assert aggregate_mismatches(world.engine) == []
    with world.engine.connect() as conn:
        n = conn.execute(select(RoomMachineStats.n)).scalars().all()
    assert sum(n) == 30


def test_the_migration_backfills_the_trials_already_stored(db_url: str) -> None:
    engine = create_db_engine(db_url)
    upgrade(engine, "0001")
    with engine.begin() as conn:
        room = {"id": 1, "name": "a", "split": "fleet", "origin": "fleet", "rows": 0, "cols": 0,
                "cell_m": 0.0254, "meta": "{}"}  # fmt: skip
        conn.execute(insert(Room), [room])
        conn.execute(insert(Machine), [
            {"id": m, "name": f"m{m}", "doc": "{}", "in_library": True, "sha256": str(m)}
            for m in (1, 2)
        ])  # fmt: skip
        conn.execute(insert(Trial), [
            {"room_id": 1, "machine_id": 1 + i % 2, "coverage": c}
            for i, c in enumerate((0.5, 0.25, 1e-200, 0.75, 0.0))
        ])  # fmt: skip
    upgrade(engine)
    assert aggregate_mismatches(engine) == []
    with engine.connect() as conn:
        rows = conn.execute(
            select(RoomMachineStats.machine_id, RoomMachineStats.n).order_by(
                RoomMachineStats.machine_id
            )
        ).all()
    assert [tuple(r) for r in rows] == [(1, 3), (2, 2)]
    engine.dispose()
