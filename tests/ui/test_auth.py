"""Console login: sessions in a cookie, CSRF and Origin on every form, bearer-only JSON API."""

from __future__ import annotations

import math
import time

import httpx
from sqlalchemy import func, select

from server.db.models import UiSession
from tests.ui.console import BASE, ORIGIN, Console, csrf_of, log_in


def test_pages_send_a_browser_without_a_session_to_the_login_form(console: Console) -> None:
    r = console.client.get("/ui/rooms", follow_redirects=False)
    assert r.status_code == 303
    assert r.headers["location"] == "/ui/login"
    htmx = console.client.get("/ui/overview/panel", headers={"HX-Request": "true"})
    assert htmx.status_code == 401
    assert htmx.headers["hx-redirect"] == "/ui/login"


def test_login_sets_a_strict_httponly_session_cookie_stored_hashed(console: Console) -> None:
    form = console.client.get("/ui/login")
    assert form.status_code == 200
    assert form.headers["content-security-policy"].startswith("default-src 'self'")
    r = console.client.post(
        "/ui/login",
        data={"csrf": csrf_of(form.text), "token": console.operator},
        headers=ORIGIN,
        follow_redirects=False,
    )
    assert (r.status_code, r.headers["location"]) == (303, "/ui/")
    cookie = next(c for c in r.headers.get_list("set-cookie") if c.startswith("fleetrec_session="))
    assert "HttpOnly" in cookie
    assert "SameSite=strict" in cookie
    assert "Path=/ui" in cookie
    assert "Secure" not in cookie  # plain HTTP here; behind TLS the cookie is Secure
    sid = cookie.split(";")[0].split("=", 1)[1]
    with console.engine.connect() as conn:
        stored = list(conn.execute(select(UiSession.id_hash)).scalars())
    assert len(stored) == 1
    assert sid not in stored[0]
    page = console.client.get("/ui/")
    assert page.status_code == 200
    assert "alice" in page.text


def test_the_session_cookie_is_secure_behind_tls(console: Console) -> None:
    from fastapi.testclient import TestClient

    tls = TestClient(console.client.app, base_url="https://testserver")
    form = tls.get("/ui/login")
    r = tls.post(
        "/ui/login",
        data={"csrf": csrf_of(form.text), "token": console.operator},
        headers={"Origin": "https://testserver"},
        follow_redirects=False,
    )
    assert r.status_code == 303
    cookie = next(c for c in r.headers.get_list("set-cookie") if c.startswith("fleetrec_session="))
    assert "Secure" in cookie


def test_bad_and_robot_tokens_cannot_log_in(console: Console) -> None:
    for token, status, says in (
        ("frt_nonsense", 401, "unknown or revoked"),
        (console.robot, 403, "robot tokens cannot log in"),
    ):
        form = console.client.get("/ui/login")
        r = console.client.post(
            "/ui/login",
            data={"csrf": csrf_of(form.text), "token": token},
            headers=ORIGIN,
            follow_redirects=False,
        )
        assert r.status_code == status
        assert says in r.text
        assert 'aria-invalid="true"' in r.text
    with console.engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(UiSession)).scalar_one() == 0


def test_a_post_without_csrf_or_from_another_origin_is_refused(console: Console) -> None:
    console.logged_in()
    csrf = console.form("/ui/rooms/r1")
    good = {"strategy": "ucb", "confirm": "yes"}
    no_token = console.client.post("/ui/rooms/r1/strategy", data=good, headers=ORIGIN)
    assert no_token.status_code == 403
    assert "CSRF" in no_token.text
    wrong = console.client.post(
        "/ui/rooms/r1/strategy", data={**good, "csrf": "x" * 40}, headers=ORIGIN
    )
    assert wrong.status_code == 403
    other = console.client.post(
        "/ui/rooms/r1/strategy",
        data={**good, "csrf": csrf},
        headers={"Origin": "http://evil.example"},
    )
    assert other.status_code == 403
    assert "Origin" in other.text
    no_origin = console.client.post("/ui/rooms/r1/strategy", data={**good, "csrf": csrf})
    assert no_origin.status_code == 403
    assert console.client.get("/rooms/r1", headers=console.op).json()["strategy"] == "neo"
    ok = console.client.post(
        "/ui/rooms/r1/strategy", data={**good, "csrf": csrf}, headers=ORIGIN, follow_redirects=False
    )
    assert ok.status_code == 303


def test_the_login_form_needs_its_csrf_token_too(console: Console) -> None:
    console.client.get("/ui/login")
    r = console.client.post("/ui/login", data={"token": console.operator}, headers=ORIGIN)
    assert r.status_code == 403


def test_logout_ends_the_session(console: Console) -> None:
    console.logged_in()
    csrf = console.form("/ui/")
    r = console.client.post(
        "/ui/logout", data={"csrf": csrf}, headers=ORIGIN, follow_redirects=False
    )
    assert (r.status_code, r.headers["location"]) == (303, "/ui/login")
    with console.engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(UiSession)).scalar_one() == 0
    assert console.client.get("/ui/", follow_redirects=False).status_code == 303


def test_a_revoked_token_ends_its_sessions(console: Console) -> None:
    console.logged_in()
    assert console.client.get("/ui/rooms", follow_redirects=False).status_code == 200
    tokens = console.client.get("/tokens", headers=console.op).json()
    alice = next(t for t in tokens if t["label"] == "alice")
    from fastapi.testclient import TestClient

    other = TestClient(console.client.app, base_url=BASE)
    other_token = console.client.post(
        "/tokens", json={"role": "operator", "label": "bob"}, headers=console.op
    ).json()["token"]
    log_in(other, other_token)
    r = other.delete(
        f"/tokens/{alice['token_id']}", headers={"Authorization": f"Bearer {other_token}"}
    )
    assert r.status_code == 200
    assert r.json()["revoked_at"] is not None
    assert console.client.get("/ui/rooms", follow_redirects=False).status_code == 303
    assert other.get("/ui/rooms", follow_redirects=False).status_code == 200


def test_an_expired_session_is_refused(console: Console) -> None:
    from sqlalchemy import update

    console.logged_in()
    with console.engine.begin() as conn:
        conn.execute(update(UiSession).values(expires_at=func.now()))
    assert console.client.get("/ui/", follow_redirects=False).status_code == 303


def test_the_json_api_ignores_the_session_cookie(console: Console) -> None:
    console.logged_in()
    for path in ("/rooms", "/stats", "/tokens"):
        r = console.client.get(path)
        assert r.status_code == 401, path
    # the cookie is not even sent outside /ui
    assert console.client.cookies.get("fleetrec_session", path="/ui")


def test_login_attempts_past_the_burst_are_throttled_per_address(console: Console) -> None:
    data = {"token": "frt_guess"}

    def attempt() -> httpx.Response:
        csrf = csrf_of(console.client.get("/ui/login").text)  # a fresh form each time
        r: httpx.Response = console.client.post(
            "/ui/login", data={**data, "csrf": csrf}, headers=ORIGIN, follow_redirects=False
        )
        return r

    t0, refused = time.monotonic(), 0
    while (throttled := attempt()).status_code == 401 and refused < 100:
        refused += 1
    # the burst (10 by default), and the one attempt a second regained meanwhile
    assert 10 <= refused <= 10 + math.ceil(time.monotonic() - t0)
    assert throttled.status_code == 429
    assert throttled.headers["Retry-After"] == "1"  # one attempt a second
    assert "too many login attempts" in throttled.text
    data["token"] = console.operator  # even the right token waits its turn
    assert attempt().status_code == 429
