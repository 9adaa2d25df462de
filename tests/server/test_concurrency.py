"""Many robots of one room at once, many rooms at once, two server processes on one database."""

from __future__ import annotations

import asyncio
import random
from pathlib import Path

import httpx
import pytest
from sqlalchemy import func, select

from fleetrec.live import live_server
from server.db.engine import create_db_engine
from server.db.models import Decision, Room, Trial
from tests.server.world import seed

pytestmark = pytest.mark.slow  # a system test: outside the quick tier

ROOMS = ["busy", "a", "b", "c"]
ROBOTS_PER_ROOM = {"busy": 12, "a": 3, "b": 3, "c": 3}
TRIALS = 8


async def robot(client: httpx.AsyncClient, token: str, room: str, n: int, acked: list[str]) -> None:
    headers = {"Authorization": f"Bearer {token}"}
    for _ in range(n):
        d = (await client.post("/recommend", json={"room_id": room}, headers=headers)).json()
        report = {"decision_id": d["decision_id"], "coverage": round(random.random(), 4)}
        for _ in range(2):  # a robot that reports twice (a retry) must not count twice
            r = await client.post("/report", json=report, headers=headers)
            assert r.status_code in (200, 201), r.text
        acked.append(d["decision_id"])


async def fleet(base: str, token: str) -> list[str]:
    acked: list[str] = []
    limits = httpx.Limits(max_connections=64)
    async with httpx.AsyncClient(base_url=base, timeout=30, limits=limits) as client:
        await asyncio.gather(*(
            robot(client, token, room, TRIALS, acked)
            for room in ROOMS for _ in range(ROBOTS_PER_ROOM[room])
        ))  # fmt: skip
    return acked


def test_concurrent_robots_on_two_server_processes(db_url: str, tmp_path: Path) -> None:
    token = seed(db_url, robot_rooms=ROOMS).robot
    engine = create_db_engine(db_url)
    with live_server(db_url, tmp_path / "server.log", workers=2) as base:
        acked = asyncio.run(fleet(base, token))
    assert len(acked) == sum(ROBOTS_PER_ROOM.values()) * TRIALS
    with engine.connect() as conn:
        trials = [str(t) for t in conn.execute(select(Trial.decision_id)).scalars()]
        assert sorted(trials) == sorted(acked)  # none lost, none counted twice
        for room in ROOMS:
            room_id = conn.execute(select(Room.id).where(Room.name == room)).scalar_one()
            numbers = (
                conn.execute(
                    select(Decision.trial)
                    .where(Decision.room_id == room_id)
                    .order_by(Decision.trial)
                )
                .scalars()
                .all()
            )
            # every decision took the next trial number of its room: a consistent history
            assert numbers == list(range(1, ROBOTS_PER_ROOM[room] * TRIALS + 1))
        assert conn.execute(select(func.count()).select_from(Decision)).scalar_one() == len(acked)
    engine.dispose()
