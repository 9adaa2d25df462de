"""A robot runs its trials through the real app and the real simulator; its outbox survives."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sqlalchemy import func, select

from formats import features_from_json, map_features
from formats.seeds import derive_seed
from formats.wire import RecommendResponse
from robot_client.api import FleetClient
from robot_client.fleet import FleetResult, folder_fleet_rooms, generated_rooms, run_fleet, run_seed
from robot_client.outbox import MemoryOutbox, Outbox, PendingReport
from robot_client.robot import Robot
from robot_client.sim import SimPool
from server.db.models import Decision, Room, Trial
from simulator import generate_room
from simulator.settings import SimSettings
from tests.robot_client.world import Server

pytestmark = pytest.mark.slow  # fleets of robots over HTTP: outside the quick tier

QUICK = SimSettings(duration_s=20.0)


def test_a_robot_runs_its_trials_and_its_pending_reports_first(
    server: Server, tmp_path: Path
) -> None:
    room = generated_rooms(1, seed=3)[0]

    async def go() -> None:
        with SimPool(QUICK, workers=0) as sim:
            async with server.http() as http:
                op = FleetClient(http, server.operator)
                await op.create_room(room.room_id)
                token = await op.create_token("robot", [room.room_id])
                bot = FleetClient(http, token)
                # a previous life of the robot: a run done, its report never acknowledged
                d = await bot.recommend(room.room_id)
                box = Outbox(tmp_path / "robot")
                box.put(PendingReport(d.decision_id, d.machine_id, d.trial, 0.123))

                async def run(dec: RecommendResponse, machine: dict[str, Any]) -> float:
                    seed = run_seed(0, room.room_id, dec.trial)
                    return await sim.coverage(room.ref, room.resolution_m, machine, seed)

                log = await Robot(bot, room.room_id, run, Outbox(tmp_path / "robot"), 4).run()
                assert log.trials == 4
                assert log.acked[0] == (d.decision_id, d.machine_id, 0.123)
                assert all(0.0 < c <= 1.0 for _, _, c in log.acked[1:])

    asyncio.run(go())
    box = Outbox(tmp_path / "robot")
    assert box.pending() == []
    assert box.acked_count == 4
    with server.engine.connect() as conn:
        stored = conn.execute(select(Trial.decision_id, Trial.coverage)).all()
    assert sorted(str(d) for d, _ in stored) == sorted(r.decision_id for r in box.acked())


def test_a_fleet_run_registers_rooms_runs_robots_and_sums_up(
    server: Server, tmp_path: Path
) -> None:
    rooms = generated_rooms(3, seed=5, prefix="f")
    seen: list[str] = []

    async def go() -> FleetResult:
        with SimPool(QUICK, workers=0) as sim:
            async with server.http() as http:
                return await run_fleet(
                    http, server.operator, rooms, 5, sim=sim, state_dir=tmp_path, bank_runs=2,
                    strategy="ucb", concurrency=2, on_trial=lambda room, _: seen.append(room),
                )  # fmt: skip

    result = asyncio.run(go())
    assert result.acked == 15
    assert len(seen) == 15
    assert [r.room_id for r in result.rooms] == ["f-0000", "f-0001", "f-0002"]
    for r in result.rooms:
        assert r.trials == 5
        assert r.strategy == "ucb"
        assert r.best_machine_id is not None
        assert len(r.coverages) == 5
    banks = [json.loads(p.read_text()) for p in (tmp_path / "banks").glob("*.json")]
    assert [b["runs"] for b in banks] == [2, 2, 2]
    assert sorted(max(b["means"].values()) for b in banks) == sorted(
        r.bank_best or 0.0 for r in result.rooms
    )
    with server.engine.connect() as conn:
        stored = sorted(str(d) for d in conn.execute(select(Trial.decision_id)).scalars())
        features = dict(conn.execute(select(Room.name, Room.features)).all())
    assert stored == sorted(result.acked_ids)
    for i in range(3):  # each robot sent its map: the server has the room's own features
        room = generate_room(5, i)
        found = features_from_json(features[f"f-{i:04d}"])
        assert found is not None
        np.testing.assert_allclose(found, map_features(room.free, room.cell_m), rtol=1e-12)


def test_a_fleet_runs_in_real_maps(server: Server, tmp_path: Path, floorplans_dir: Path) -> None:
    rooms = folder_fleet_rooms(floorplans_dir, 2, prefix="map")
    assert all(r.room_id.startswith("map-") for r in rooms)

    async def go() -> FleetResult:
        with SimPool(QUICK, workers=0) as sim:
            async with server.http() as http:
                return await run_fleet(http, server.operator, rooms, 3, sim=sim,
                                       state_dir=tmp_path)  # fmt: skip

    result = asyncio.run(go())
    assert result.acked == 6
    assert [r.trials for r in result.rooms] == [3, 3]


def test_a_run_is_seeded_by_the_one_rule_for_seeds() -> None:
    assert run_seed(7, "kitchen", 3) == derive_seed(7, "run", "kitchen", 3)
    assert len({run_seed(0, room, t) for room in ("a", "b") for t in range(50)}) == 100


def test_a_trial_is_one_round_trip_and_documents_are_fetched_by_digest(server: Server) -> None:
    seen: list[str] = []
    decisions: list[RecommendResponse] = []

    async def go() -> None:
        async with server.http() as http:
            op = FleetClient(http, server.operator)
            await op.create_room("hall")
            token = await op.create_token("robot", ["hall"])
            bot = FleetClient(http, token, observer=lambda route, _, __: seen.append(route))

            async def run(d: RecommendResponse, machine: dict[str, Any]) -> float:
                assert machine["format"] == "fleetrec.machine/1"
                decisions.append(d)
                return 0.25 + 0.05 * (d.machine_id % 3)

            log = await Robot(bot, "hall", run, MemoryOutbox(), 8).run()
            assert log.trials == 8

    asyncio.run(go())
    assert seen.count("/recommend") == 1  # the first trial; the others came with a report
    assert seen.count("/report") == 8
    digests = {d.machine_sha256 for d in decisions}
    assert None not in digests
    assert seen.count("/machines/{id}") == len(digests)  # each document fetched once
    assert [d.trial for d in decisions] == list(range(1, 9))
    with server.engine.connect() as conn:  # the last report asked for no next decision
        assert conn.execute(select(func.count()).select_from(Decision)).scalar_one() == 8
        assert conn.execute(select(func.count()).select_from(Trial)).scalar_one() == 8
