"""One round trip per trial: ``POST /report`` with ``"next": true`` answers the room's next
decision, made by the same ``decide()`` as ``POST /recommend`` (so what is evaluated is still
what is served), stored before it is answered, on a history that includes the report."""

from __future__ import annotations

import pytest
from sqlalchemy import func, select

from recommend.strategies import STRATEGIES
from server.db.models import Decision, Trial
from tests.server.world import TRIALS, Served, World, coverage_of, recommend

pytestmark = pytest.mark.slow  # a system test: outside the quick tier


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_the_sequence_served_by_next_is_the_evaluated_one(served: Served, name: str) -> None:
    client, op, column = served.client, served.op, served.column
    room = served.add_room(f"next-{name}", name)
    d = client.post("/recommend", json={"room_id": room}, headers=op).json()
    arms = []
    for t in range(TRIALS):
        assert d["trial"] == t + 1
        arm = column[d["machine_id"]]
        arms.append(arm)
        report = {"decision_id": d["decision_id"], "coverage": coverage_of(arm, t), "next": True}
        r = client.post("/report", json=report, headers=op)
        assert r.status_code == 201, r.text
        d = r.json()["next"]
    assert served.offline_arms(served.offline(name), room) == arms


def test_next_is_stored_first_and_sees_the_report(world: World) -> None:
    w = world
    d = recommend(w)
    r = w.client.post("/report", json={"decision_id": d["decision_id"], "coverage": 0.7,
                                       "next": True}, headers=w.bot)  # fmt: skip
    assert r.status_code == 201
    body = r.json()
    nxt = body["next"]
    assert set(nxt) == set(d)  # the object POST /recommend answers
    assert (nxt["room_id"], nxt["trial"]) == ("r1", 2)
    with w.engine.connect() as conn:
        stored = conn.execute(
            select(Decision.machine_id, Decision.trial).where(Decision.id == nxt["decision_id"])
        ).one()
        assert tuple(stored) == (nxt["machine_id"], 2)
    room = w.client.get("/rooms/r1", headers=w.op).json()
    assert [(m["machine_id"], m["count"]) for m in room["machines"]] == [(d["machine_id"], 1)]
    own = {"room_id": "r2", "machine_id": 2, "coverage": 0.5, "report_id": "own-1", "next": True}
    first = w.client.post("/report", json=own, headers=w.bot)
    assert first.status_code == 201
    assert first.json()["next"]["room_id"] == "r2"
    again = w.client.post("/report", json=own, headers=w.bot)
    assert again.status_code == 200
    assert again.json() == first.json()  # the same next decision, not another one


def test_a_refused_report_makes_no_decision(world: World) -> None:
    w = world
    w.client.post("/rooms", json={"room_id": "r3"}, headers=w.op)
    other = w.client.post("/recommend", json={"room_id": "r3"}, headers=w.op).json()
    cases = [
        ({"decision_id": other["decision_id"], "coverage": 0.5, "next": True}, 403),
        ({"decision_id": "no-such", "coverage": 0.5, "next": True}, 404),
        ({"decision_id": other["decision_id"], "coverage": 0.5, "next": "yes"}, 422),
    ]
    with w.engine.connect() as conn:
        before = conn.execute(select(func.count()).select_from(Decision)).scalar_one()
    for body, status in cases:
        r = w.client.post("/report", json=body, headers=w.bot)
        assert r.status_code == status, r.text
    with w.engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(Decision)).scalar_one() == before
        assert conn.execute(select(func.count()).select_from(Trial)).scalar_one() == 0
