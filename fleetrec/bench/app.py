"""The app's own time for a robot's request, in-process, against the bare echo's, side by side.

No socket, no uvicorn, no database: the app is called as an ASGI application, its group commit
answers every job at once with a stored trial and its next decision, so what is timed is the
HTTP stack inside the app (Starlette, FastAPI, pydantic, our middleware and the route) for
``POST /report`` with ``"next": true``. The echo (``server/echo.py``) is timed the same way in
the same process. Median microseconds per request of ``requests`` calls after a warm-up.
"""

from __future__ import annotations

import asyncio
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from formats import RecommendResponse, TrialRead

Scope = dict[str, Any]


def _scope(path: str, body: bytes, token: str) -> Scope:
    headers = [(b"host", b"bench"), (b"content-type", b"application/json"),
               (b"content-length", str(len(body)).encode()),
               (b"authorization", f"Bearer {token}".encode())]  # fmt: skip
    return {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
            "scheme": "http", "path": path, "raw_path": path.encode(), "query_string": b"",
            "root_path": "", "headers": headers, "client": ("127.0.0.1", 1),
            "server": ("127.0.0.1", 80), "state": {}}  # fmt: skip


async def _time(app: Any, path: str, payload: dict[str, Any], token: str, n: int) -> float:
    """Median microseconds of ``n`` calls of ``app`` (a 2xx each, or RuntimeError)."""
    body = json.dumps(payload).encode()
    scope = _scope(path, body, token)
    sent: list[dict[str, Any]] = []

    async def receive() -> dict[str, Any]:
        return {"type": "http.request", "body": body, "more_body": False}

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    times = []
    for _ in range(n):
        sent.clear()
        t0 = time.perf_counter()
        await app(dict(scope), receive, send)
        times.append(time.perf_counter() - t0)
        if not 200 <= sent[0]["status"] < 300:
            raise RuntimeError(f"{path} answered {sent[0]['status']}: {sent[1].get('body')!r}")
    return statistics.median(times) * 1e6


async def _bench(url: str, token: str, requests: int) -> dict[str, float]:
    from server import Settings, create_app, create_echo_app
    from server.services import Reported

    app = create_app(Settings(database_url=url))
    decision = RecommendResponse(
        decision_id="d-2", room_id="bench-0", machine_id=1, trial=2, strategy="neo",
        predicted_coverage=0.5, score=0.6, machine_sha256="0" * 64,
    )  # fmt: skip
    trial = TrialRead(trial_id=1, room_id="bench-0", machine_id=1, coverage=0.5,
                      decision_id="d-1", report_id=None, next=decision)  # fmt: skip
    answer = Reported(trial, True)

    async def at_once(job: object) -> Reported:
        return answer

    report = {"decision_id": "d-1", "coverage": 0.5, "next": True}
    async with app.router.lifespan_context(app):
        app.state.fleetrec.hot.submit = at_once
        await _time(app, "/report", report, token, max(10, requests // 10))
        ours = await _time(app, "/report", report, token, requests)
    echo = create_echo_app()
    payload = {"room_id": "bench-0", "coverage": 0.5}
    await _time(echo, "/echo", payload, token, max(10, requests // 10))
    bare = await _time(echo, "/echo", payload, token, requests)
    return {"report_us": round(ours, 1), "echo_us": round(bare, 1),
            "report_over_echo": round(ours / bare, 3)}  # fmt: skip


def bench_app(requests: int = 3000) -> dict[str, Any]:
    """The app's and the echo's median time per request, in-process; a JSON-ready dict."""
    from fleetrec.bench.server import _robot_tokens, _seeded

    with tempfile.TemporaryDirectory() as d:
        url = f"sqlite:///{Path(d) / 'app.db'}"
        _, token = _seeded(url, lambda conn: _robot_tokens(conn, 1))
        out: dict[str, Any] = asyncio.run(_bench(url, token, requests))
    out.update(requests=requests, load_average=os.getloadavg()[0])
    return out
