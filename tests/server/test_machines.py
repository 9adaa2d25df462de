"""Uploaded machines: validated by the format's model before they are stored, then served."""

from __future__ import annotations

import pytest
from sqlalchemy import func, select

from formats.machine import Machine
from server.db.models import Machine as MachineRow
from simulator.randmachine import random_machines
from tests.server.world import World


def test_operators_upload_machines_that_robots_can_run(world: World) -> None:
    doc = random_machines(1, seed=9)[0].to_json_dict()
    r = world.client.post("/machines", json={"name": "mine-1", "machine": doc}, headers=world.op)
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["name"] == "mine-1"
    assert body["in_library"] is False
    fetched = world.client.get(f"/machines/{body['machine_id']}", headers=world.bot)
    assert fetched.status_code == 200
    assert Machine.from_dict(fetched.json()) == Machine.from_dict(doc)
    assert fetched.headers["ETag"] == f'"{body["sha256"]}"'
    again = world.client.post(
        "/machines", json={"name": "mine-1", "machine": doc}, headers=world.op
    )
    assert again.status_code == 409
    assert again.json()["code"] == "conflict"


@pytest.mark.parametrize("who", ["op", "bot"])
def test_bad_uploads_are_refused_and_store_nothing(world: World, who: str) -> None:
    with world.engine.connect() as conn:
        before = conn.execute(select(func.count()).select_from(MachineRow)).scalar_one()
    doc = random_machines(1, seed=9)[0].to_json_dict()
    doc["transitions"] = [{"from": doc["states"][0]["name"], "on": "sneeze", "to": ["ghost"]}]
    r = world.client.post(
        "/machines", json={"name": "broken", "machine": doc}, headers=getattr(world, who)
    )
    if who == "bot":
        assert r.status_code == 403
    else:
        assert r.status_code == 422
        assert r.json() == {
            "code": "invalid",
            "detail": "machine: transitions[0].on: unknown event 'sneeze' "
            "(collision, bump<N> or a timer of this machine)",
        }
    for bad_body in ({"name": "x"}, {"name": "", "machine": doc}, {"machine": doc}):
        assert world.client.post("/machines", json=bad_body, headers=world.op).status_code == 422
    with world.engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(MachineRow)).scalar_one() == before
