"""The console's administration pages: tokens (list, create, revoke), audit, activity."""

from __future__ import annotations

import datetime as dt
import re

from sqlalchemy import update

from server.db.models import Decision
from tests.ui.console import ORIGIN, Console


def test_tokens_are_listed_created_once_and_revoked(console: Console) -> None:
    c = console.logged_in()
    r = c.get("/ui/tokens")
    assert r.status_code == 200
    assert "alice" in r.text
    assert "bot-1" in r.text
    assert console.operator not in r.text
    csrf = console.form("/ui/tokens")
    made = c.post(
        "/ui/tokens",
        headers=ORIGIN,
        data={"csrf": csrf, "role": "robot", "label": "vac-7", "rooms": "r1, kitchen"},
    )
    assert made.status_code == 201
    secret = re.search(r'<code class="secret" id="secret">([^<]+)</code>', made.text)
    assert secret is not None
    token = secret.group(1)
    rec = c.post(
        "/recommend", json={"room_id": "kitchen"}, headers={"Authorization": f"Bearer {token}"}
    )
    assert rec.status_code == 200
    assert token not in c.get("/ui/tokens").text  # shown once
    listed = c.get("/tokens", headers=console.op).json()
    new = next(t for t in listed if t["label"] == "vac-7")
    assert new["room_ids"] == ["kitchen", "r1"]
    gone = c.post(
        f"/ui/tokens/{new['token_id']}/revoke",
        data={"csrf": csrf},
        headers=ORIGIN,
        follow_redirects=False,
    )
    assert gone.status_code == 303
    after = c.get("/tokens", headers=console.op).json()
    assert next(t for t in after if t["label"] == "vac-7")["revoked_at"] is not None
    refused = c.post(
        "/recommend", json={"room_id": "kitchen"}, headers={"Authorization": f"Bearer {token}"}
    )
    assert refused.status_code == 401
    assert c.post("/ui/tokens/99999/revoke", data={"csrf": csrf}, headers=ORIGIN).status_code == 404


def test_a_bad_token_form_shows_the_error_at_the_field_and_stores_nothing(console: Console) -> None:
    c = console.logged_in()
    csrf = console.form("/ui/tokens")
    before = len(c.get("/tokens", headers=console.op).json())
    for data, field in (
        ({"role": "robot", "rooms": ""}, "rooms"),
        ({"role": "admin"}, "role"),
        ({"role": "robot", "rooms": "bad room!"}, "rooms"),
        ({"role": "operator", "rooms": "r1"}, "rooms"),
    ):
        r = c.post("/ui/tokens", data={"csrf": csrf, **data}, headers=ORIGIN)
        assert r.status_code == 422
        assert f'id="{field}-error"' in r.text
    assert len(c.get("/tokens", headers=console.op).json()) == before


def test_the_token_api_lists_and_revokes(console: Console) -> None:
    r = console.client.get("/tokens", headers=console.op)
    assert r.status_code == 200
    assert {t["label"] for t in r.json()} == {"alice", "bot-1"}
    assert all("token" not in t for t in r.json())
    robot = {"Authorization": f"Bearer {console.robot}"}
    assert console.client.get("/tokens", headers=robot).status_code == 403
    bot = next(t for t in r.json() if t["label"] == "bot-1")
    first = console.client.delete(f"/tokens/{bot['token_id']}", headers=console.op)
    assert first.status_code == 200
    again = console.client.delete(f"/tokens/{bot['token_id']}", headers=console.op)
    assert again.json()["revoked_at"] == first.json()["revoked_at"]
    assert console.client.delete("/tokens/4242", headers=console.op).status_code == 404
    assert (
        console.client.post("/recommend", json={"room_id": "r1"}, headers=robot).status_code == 401
    )


def test_audit_records_who_did_what(console: Console) -> None:
    c = console.logged_in()
    csrf = console.form("/ui/rooms/r1")
    c.post(
        "/ui/rooms/r1/strategy",
        data={"csrf": csrf, "strategy": "ucb", "confirm": "yes"},
        headers=ORIGIN,
    )
    c.put("/rooms/r2/strategy", json={"strategy": "random"}, headers=console.op)
    c.post("/ui/tokens", data={"csrf": csrf, "role": "operator", "label": "carol"}, headers=ORIGIN)
    doc = {
        "states": [{"name": "a", "instruction": {"kind": "drive", "v": 1, "w": 0}}],
        "initial": "a",
    }
    c.post("/machines", json={"name": "m-up", "machine": doc}, headers=console.op)
    r = c.get("/ui/audit")
    assert r.status_code == 200
    rows = re.findall(r"<tr><td>[^<]+</td><td>([^<]+)</td><td>([^<]+)</td>", r.text)
    assert [a for _, a in rows] == ["machine", "token.create", "strategy", "strategy", "login"]
    assert {w for w, _ in rows} == {"alice"}
    only = c.get("/ui/audit?action=strategy").text
    assert "/ui/rooms/r1" in only
    assert "/ui/rooms/r2" in only
    assert "token.create" not in only.split('id="audit"')[1]
    assert c.get("/ui/audit?action=bogus").status_code == 422


def test_activity_shows_quiet_robots_rates_and_rejections(console: Console) -> None:
    console.trials("r1", 3)
    robot = {"Authorization": f"Bearer {console.robot}"}
    open_one = console.client.post("/recommend", json={"room_id": "r2"}, headers=robot).json()
    with console.engine.begin() as conn:
        conn.execute(
            update(Decision)
            .where(Decision.id == open_one["decision_id"])
            .values(created_at=dt.datetime.now(dt.UTC) - dt.timedelta(hours=1))
        )
    console.client.post("/recommend", json={"room_id": "r1"}, headers={"Authorization": "Bearer x"})
    c = console.logged_in()
    r = c.get("/ui/activity")
    assert r.status_code == 200
    quiet = r.text.split('id="quiet"')[1].split("</table>")[0]
    assert "/ui/rooms/r2" in quiet
    assert "/ui/rooms/r1" not in quiet
    rates = r.text.split('id="rates"')[1].split("</table>")[0]
    assert '<a href="/ui/rooms/r1">r1</a></td><td class="num">3</td>' in rates
    rejected = r.text.split('id="rejected"')[1].split("</table>")[0]
    assert "<td>401</td><td>POST</td><td>/recommend</td>" in rejected
    later = c.get("/ui/activity?quiet_min=120").text.split('id="quiet"')[1]
    assert "/ui/rooms/r2" not in later.split("</table>")[0]
