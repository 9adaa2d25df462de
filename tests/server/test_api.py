"""The fleet API in-process, on SQLite and PostgreSQL: robots' calls, operators', access, errors."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import func, select

from recommend.config import RecommenderConfig
from server.app import create_app
from server.db.models import Decision, Machine, Trial
from server.settings import Settings
from tests.server.world import JSON, N_MACHINES, World, recommend


def trials_stored(w: World) -> int:
    with w.engine.connect() as conn:
        return int(conn.execute(select(func.count()).select_from(Trial)).scalar_one())


def report(w: World, headers: dict[str, str] | None = None, **body: object) -> JSON:
    """POST /report, which must store a new trial (201)."""
    r = w.client.post("/report", json=body, headers=headers or w.bot)
    assert r.status_code == 201, r.text
    stored: JSON = r.json()
    return stored


def add_room(w: World, name: str) -> None:
    """POST /rooms as the operator, which must register the room (201)."""
    r = w.client.post("/rooms", json={"room_id": name}, headers=w.op)
    assert r.status_code == 201, r.text


def test_recommend_stores_the_decision_before_returning_it(world: World) -> None:
    d = recommend(world)
    assert set(d) == {
        "decision_id",
        "room_id",
        "machine_id",
        "trial",
        "strategy",
        "predicted_coverage",
        "score",
        "machine_sha256",
    }
    assert (d["room_id"], d["trial"], d["strategy"]) == ("r1", 1, "neo")
    assert 1 <= d["machine_id"] <= N_MACHINES
    with world.engine.connect() as conn:
        row = conn.execute(
            select(Decision.machine_id, Decision.trial).where(Decision.id == d["decision_id"])
        ).one()
        sha = conn.execute(select(Machine.sha256).where(Machine.id == d["machine_id"])).scalar()
    assert tuple(row) == (d["machine_id"], 1)
    assert d["machine_sha256"] == sha  # the digest of the document GET /machines/{id} serves
    etag = world.client.get(f"/machines/{d['machine_id']}", headers=world.bot).headers["ETag"]
    assert etag == f'"{sha}"'
    assert recommend(world)["trial"] == 2
    assert recommend(world, "r2")["trial"] == 1


def test_report_for_a_decision(world: World) -> None:
    d = recommend(world)
    first = world.client.post(
        "/report", json={"decision_id": d["decision_id"], "coverage": 0.42}, headers=world.bot
    )
    assert first.status_code == 201
    t = first.json()
    assert (t["room_id"], t["machine_id"], t["coverage"], t["decision_id"]) == (
        "r1",
        d["machine_id"],
        0.42,
        d["decision_id"],
    )
    again = world.client.post(
        "/report", json={"decision_id": d["decision_id"], "coverage": 0.42}, headers=world.bot
    )
    assert again.status_code == 200
    assert again.json() == t
    other = world.client.post(
        "/report", json={"decision_id": d["decision_id"], "coverage": 0.5}, headers=world.bot
    )
    assert other.status_code == 409
    assert other.json()["code"] == "conflict"
    assert trials_stored(world) == 1


def test_bad_reports_are_refused_and_lose_nothing(world: World) -> None:
    d = recommend(world)
    ok = world.client.post(
        "/report", json={"decision_id": d["decision_id"], "coverage": 0.3}, headers=world.bot
    )
    assert ok.status_code == 201
    cases = [
        ({"decision_id": "no-such-decision", "coverage": 0.3}, 404, "not_found"),
        ({"decision_id": d["decision_id"], "coverage": 1.5}, 422, "invalid"),
        ({"decision_id": d["decision_id"], "coverage": -0.1}, 422, "invalid"),
        ({"decision_id": d["decision_id"], "coverage": "high"}, 422, "invalid"),
        ({"decision_id": d["decision_id"]}, 422, "invalid"),
        ({"coverage": 0.3}, 422, "invalid"),
        ({"decision_id": d["decision_id"], "coverage": 0.3, "room_id": "r1"}, 422, "invalid"),
        ({"room_id": "r1", "machine_id": 999, "coverage": 0.3, "report_id": "x"}, 404, "not_found"),
        (  # a robot hears the same of a room that does not exist as of one not its own
            {"room_id": "nowhere", "machine_id": 1, "coverage": 0.3, "report_id": "x"},
            403,
            "forbidden",
        ),
    ]
    for payload, status, code in cases:
        r = world.client.post("/report", json=payload, headers=world.bot)
        assert r.status_code == status, (payload, r.text)
        assert set(r.json()) == {"detail", "code"}
        assert r.json()["code"] == code
    raw = world.client.post(
        "/report",
        content=b'{"decision_id": "x", "coverage": NaN}',
        headers={**world.bot, "content-type": "application/json"},
    )
    assert raw.status_code == 422
    garbage = world.client.post(
        "/report", content=b"{not json", headers={**world.bot, "content-type": "application/json"}
    )
    assert garbage.status_code == 422
    assert trials_stored(world) == 1


def test_self_chosen_runs_are_idempotent_by_report_id(world: World) -> None:
    rep = {"room_id": "r2", "machine_id": 3, "coverage": 0.61, "report_id": "run-0001"}
    assert world.client.post("/report", json=rep, headers=world.bot).status_code == 201
    assert world.client.post("/report", json=rep, headers=world.bot).status_code == 200
    assert (
        world.client.post("/report", json={**rep, "coverage": 0.6}, headers=world.bot).status_code
        == 409
    )
    assert (
        world.client.post(
            "/report", json={**rep, "report_id": "run-0002"}, headers=world.bot
        ).status_code
        == 201
    )
    assert trials_stored(world) == 2
    room = world.client.get("/rooms/r2", headers=world.bot).json()
    assert room["machines"] == [{"machine_id": 3, "count": 2, "mean": 0.61}]
    assert room["trials"] == 2


def test_history_drives_the_next_choice(world: World) -> None:
    for _ in range(6):
        d = recommend(world)
        cov = 0.9 if d["machine_id"] == 1 else 0.05
        report(world, decision_id=d["decision_id"], coverage=cov)
    # machine 1 is far the best measured once tried; make sure it was tried, then it should win
    report(world, room_id="r1", machine_id=1, coverage=0.9, report_id="a")
    report(world, room_id="r1", machine_id=1, coverage=0.92, report_id="b")
    assert recommend(world)["machine_id"] == 1
    room = world.client.get("/rooms/r1", headers=world.op).json()
    assert len(room["history"]) == 8


def test_access_control(world: World) -> None:
    assert world.client.get("/health").status_code == 200
    r = world.client.post("/recommend", json={"room_id": "r1"})
    assert r.status_code == 401
    assert r.json()["code"] == "unauthorized"
    assert (
        world.client.post(
            "/recommend", json={"room_id": "r1"}, headers=world.auth("frt_wrong")
        ).status_code
        == 401
    )
    add_room(world, "r3")
    assert (
        world.client.post("/recommend", json={"room_id": "r3"}, headers=world.bot).status_code
        == 403
    )
    for path in ("/rooms", "/stats", "/ratings", "/metrics"):
        assert world.client.get(path, headers=world.bot).status_code == 403, path
        assert world.client.get(path, headers=world.op).status_code == 200, path
    assert world.client.get("/machines/1", headers=world.bot).status_code == 200
    new = world.client.post("/tokens", json={"role": "robot", "room_ids": ["r9"]}, headers=world.op)
    assert new.status_code == 201
    token = new.json()["token"]
    assert (
        world.client.post(
            "/recommend", json={"room_id": "r9"}, headers=world.auth(token)
        ).status_code
        == 200
    )
    assert (
        world.client.post("/tokens", json={"role": "operator"}, headers=world.bot).status_code
        == 403
    )


def test_machine_documents_are_cacheable(world: World) -> None:
    r = world.client.get("/machines/2", headers=world.bot)
    assert r.status_code == 200
    assert r.json()["format"] == "fleetrec.machine/1"
    etag = r.headers["etag"]
    again = world.client.get("/machines/2", headers={**world.bot, "If-None-Match": etag})
    assert again.status_code == 304
    assert world.client.get("/machines/999", headers=world.bot).status_code == 404


def test_operators_manage_rooms_and_read_the_database(world: World) -> None:
    created = world.client.post(
        "/rooms", json={"room_id": "hall", "strategy": "random"}, headers=world.op
    )
    assert created.status_code == 201
    assert created.json()["strategy"] == "random"
    assert (
        world.client.post("/rooms", json={"room_id": "hall"}, headers=world.op).status_code == 409
    )
    assert (
        world.client.post(
            "/rooms", json={"room_id": "x", "strategy": "magic"}, headers=world.op
        ).status_code
        == 422
    )
    put = world.client.put(
        "/rooms/hall/strategy", json={"strategy": "ucb", "params": {"c": 0.02}}, headers=world.op
    )
    assert put.status_code == 200
    assert put.json()["strategy"] == "ucb"
    bad = world.client.put(
        "/rooms/hall/strategy", json={"strategy": "ucb", "params": {"nope": 1}}, headers=world.op
    )
    assert bad.status_code == 422
    assert (
        world.client.get("/rooms?split=train&limit=5", headers=world.op).json()[0]["room_id"]
        == "train-0000"
    )
    preds = world.client.get("/rooms/hall/predictions", headers=world.op).json()
    assert len(preds) == N_MACHINES
    assert all(0 <= p["mean"] <= 1 and p["sd"] >= 0 for p in preds)
    ratings = world.client.get("/ratings?room_id=train-0003&limit=3", headers=world.op).json()
    assert [r["machine_id"] for r in ratings] == [1, 2, 3]
    csv = world.client.get(
        "/ratings?machine_id=2&limit=4", headers={**world.op, "Accept": "text/csv"}
    )
    assert csv.headers["content-type"].startswith("text/csv")
    assert csv.text.splitlines()[0] == "room_id,machine_id,coverage,runs,source"
    assert len(csv.text.splitlines()) == 5
    stats = world.client.get("/stats", headers=world.op).json()
    assert stats["rooms"]["train"] == 40
    assert stats["library"] == N_MACHINES
    metrics = world.client.get("/metrics", headers=world.op).text
    assert "fleetrec_requests_total" in metrics
    assert "fleetrec_request_seconds_bucket" in metrics


def test_fleet_rooms_join_the_rating_matrix(world: World) -> None:
    assert world.client.get("/stats", headers=world.op).json()["fleet_rooms_in_R"] == 0
    for m in (1, 2, 3):  # fleet_join_min is 3 in this world
        report(world, room_id="r2", machine_id=m, coverage=0.2 * m, report_id=f"j{m}")
    assert world.client.get("/stats", headers=world.op).json()["fleet_rooms_in_R"] == 1


def test_unknown_routes_and_methods_have_the_error_shape(world: World) -> None:
    r = world.client.get("/nowhere", headers=world.op)
    assert r.status_code == 404
    assert set(r.json()) == {"detail", "code"}
    r = world.client.get("/recommend", headers=world.op)
    assert r.status_code == 405
    assert r.json()["code"] == "method_not_allowed"


def test_a_robot_cannot_report_another_rooms_decision(world: World) -> None:
    add_room(world, "r3")
    d = world.client.post("/recommend", json={"room_id": "r3"}, headers=world.op).json()
    r = world.client.post(
        "/report", json={"decision_id": d["decision_id"], "coverage": 0.4}, headers=world.bot
    )
    assert r.status_code == 403
    assert r.json()["code"] == "forbidden"
    assert trials_stored(world) == 0
    ok = world.client.post(
        "/report", json={"decision_id": d["decision_id"], "coverage": 0.4}, headers=world.op
    )
    assert ok.status_code == 201
    assert ok.json()["room_id"] == "r3"


def test_a_database_that_is_down_gives_503_in_the_error_shape() -> None:
    dead = "postgresql://postgres@127.0.0.1:9/nowhere"  # nothing listens on port 9
    with TestClient(create_app(Settings(database_url=dead))) as client:
        r = client.post(
            "/recommend", json={"room_id": "r1"}, headers={"Authorization": "Bearer frt_x"}
        )
    assert r.status_code == 503
    assert r.json()["code"] == "unavailable"
    assert r.headers["Retry-After"] == "1"


def test_stats_show_the_configuration_the_server_runs(world: World) -> None:
    stats = world.client.get("/stats", headers=world.op).json()
    assert stats["recommender"] == RecommenderConfig(fleet_join_min=3).model_dump(mode="json")
