"""Uploaded machines: the server's validator agrees with the simulator's, and the upload API."""

from __future__ import annotations

import copy
import json
import random
from typing import Any

import pytest
from sqlalchemy import func, select

from server.db.models import Machine as MachineRow
from server.services.machines import SCHEMA_PATH, machine_problems
from simulator.machine import Machine, MachineError, json_schema
from simulator.randmachine import random_machines
from tests.server.conftest import World


def simulator_accepts(doc: Any) -> bool:
    try:
        Machine.from_dict(doc)
    except MachineError:
        return False
    return True


def test_the_server_ships_the_simulators_schema() -> None:
    assert json.loads(SCHEMA_PATH.read_text()) == json_schema()


def bad_documents(good: dict[str, Any]) -> list[dict[str, Any]]:
    """Documents each broken in one way."""
    out = []

    def broken(change: Any) -> None:
        doc = copy.deepcopy(good)
        change(doc)
        out.append(doc)

    broken(lambda d: d.update(colour="red"))
    broken(lambda d: d.update(initial="nowhere"))
    broken(lambda d: d.update(format="fleetrec.machine/2"))
    broken(lambda d: d.update(states=[]))
    broken(lambda d: d.pop("states"))
    broken(lambda d: d["states"].append(copy.deepcopy(d["states"][0])))
    broken(lambda d: d["states"][0].update(name="9lives"))
    broken(lambda d: d["states"][0].update(instruction={"kind": "drive", "v": 1.5, "w": 0}))
    broken(lambda d: d["states"][0].update(instruction={"kind": "spiral", "v0": "fast"}))
    broken(lambda d: d["states"][0].update(instruction={"kind": "hover"}))
    broken(lambda d: d["states"][0]["instruction"].update(extra=1))
    broken(lambda d: d.update(timers=[{"name": "bump0", "seconds": 1.0}]))
    broken(lambda d: d.update(timers=[{"name": "t", "seconds": 0.0}]))
    broken(lambda d: d.update(timers=[{"name": "t", "seconds": 1}, {"name": "t", "seconds": 2}]))
    first = good["states"][0]["name"]
    broken(lambda d: d.update(transitions=[{"from": "ghost", "on": "collision", "to": [first]}]))
    broken(lambda d: d.update(transitions=[{"from": first, "on": "sneeze", "to": [first]}]))
    broken(lambda d: d.update(transitions=[{"from": first, "on": "collision", "to": ["ghost"]}]))
    broken(lambda d: d.update(transitions=[{"from": first, "on": "collision", "to": []}]))
    return out


def test_the_server_and_the_simulator_agree_on_every_document() -> None:
    docs = [m.to_json_dict() for m in random_machines(40, seed=3)]
    for doc in docs:
        assert machine_problems(doc) == []
        assert simulator_accepts(doc)
    rng = random.Random(0)
    for doc in docs[:6]:
        for bad in bad_documents(doc):
            problems = machine_problems(bad)
            assert problems, bad
            assert not simulator_accepts(bad), bad
    # random single-value mutations: both say yes, or both say no
    for doc in docs:
        for _ in range(10):
            mutant = copy.deepcopy(doc)
            state = rng.choice(mutant["states"])
            ins = state["instruction"]
            key = rng.choice([k for k in ins if k != "kind"])
            ins[key] = rng.choice([-20.0, -1.0, 0.3, 1.0, 1.01, 11.9, 12.5, True, None, "x"])
            assert (machine_problems(mutant) == []) == simulator_accepts(mutant), mutant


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
        assert r.json()["code"] == "invalid"
        assert "transitions[0].on" in r.json()["detail"]
    for bad_body in ({"name": "x"}, {"name": "", "machine": doc}, {"machine": doc}):
        assert world.client.post("/machines", json=bad_body, headers=world.op).status_code == 422
    with world.engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(MachineRow)).scalar_one() == before
