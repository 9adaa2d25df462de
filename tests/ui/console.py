"""The console's test helpers: its address, logging in, and a client with its tokens."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass

import httpx
from fastapi.testclient import TestClient
from sqlalchemy import Engine

BASE = "http://testserver"
ORIGIN = {"Origin": BASE}


def csrf_of(html: str) -> str:
    """The CSRF token of the first form of a page."""
    found = re.search(r'name="csrf" value="([^"]+)"', html)
    assert found is not None, "no CSRF field on the page"
    return found.group(1)


def drawn(client: TestClient, path: str) -> httpx.Response:
    """GET a chart, asking again while the console answers its placeholder (a chart still being
    drawn, which a loaded machine can take longer than the request's wait for): the drawn one,
    within 30 s."""
    deadline = time.monotonic() + 30.0
    while True:
        r: httpx.Response = client.get(path)
        if r.headers.get("content-type") != "image/svg+xml":
            return r
        assert time.monotonic() < deadline, f"{path} was never drawn"
        time.sleep(0.1)


def log_in(client: TestClient, token: str) -> TestClient:
    """Log ``client`` in with ``token`` through the login form."""
    form = client.get("/ui/login")
    r = client.post(
        "/ui/login",
        data={"csrf": csrf_of(form.text), "token": token},
        headers=ORIGIN,
        follow_redirects=False,
    )
    assert r.status_code == 303, r.text
    return client


@dataclass
class Console:
    """A client on a seeded database with a little fleet history, and its tokens."""

    client: TestClient
    engine: Engine
    operator: str
    robot: str

    @property
    def op(self) -> dict[str, str]:
        """Operator bearer headers (the JSON API)."""
        return {"Authorization": f"Bearer {self.operator}"}

    def trials(self, room: str = "r1", n: int = 4, coverage: float = 0.4) -> None:
        """``n`` decided and reported trials in ``room``."""
        h = {"Authorization": f"Bearer {self.robot}"}
        for i in range(n):
            d = self.client.post("/recommend", json={"room_id": room}, headers=h).json()
            r = self.client.post(
                "/report",
                json={"decision_id": d["decision_id"], "coverage": coverage + i / 100},
                headers=h,
            )
            assert r.status_code == 201, r.text

    def logged_in(self) -> TestClient:
        """The client, logged in as the operator."""
        return log_in(self.client, self.operator)

    def form(self, path: str) -> str:
        """The CSRF token of the page at ``path``."""
        return csrf_of(self.client.get(path).text)
