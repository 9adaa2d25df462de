"""A typed client of the fleet server's HTTP API, over an injected ``httpx.AsyncClient``.

Give it a client with a ``base_url`` (a real server) or with ``httpx.ASGITransport`` (the app in
process, for tests). Requests that fail on the network, or with 429 or a 5xx, are sent again
after a jittered exponential backoff; other errors raise ``ApiError`` with the server's code.
Robots only use idempotent requests in a retry loop: a report carries its decision id (or its
report id), so a report that reached the server twice is stored once.
"""

from __future__ import annotations

import asyncio
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx

from robot_client.retry import RetryPolicy, retry_after_s, retryable_error, retryable_status

Observer = Callable[[str, int, float], None]
"""Called after every attempt with (route, status, seconds); status 0 for a network error."""


class ApiError(Exception):
    """The server refused a request (a 4xx other than 429), or it kept failing until give-up."""

    def __init__(self, status: int, code: str, detail: str) -> None:
        super().__init__(
            f"{status} {code}: {detail}" if status else f"cannot reach the server: {detail}"
        )
        self.status, self.code, self.detail = status, code, detail


@dataclass(frozen=True)
class Decision:
    """What ``POST /recommend`` returns: the machine to run next, as stored by the server."""

    decision_id: str
    room_id: str
    machine_id: int
    trial: int
    strategy: str
    predicted_coverage: float | None
    score: float | None


@dataclass(frozen=True)
class StoredTrial:
    """What ``POST /report`` returns; ``new`` is False when the same report was stored before."""

    trial_id: int
    room_id: str
    machine_id: int
    coverage: float
    decision_id: str | None
    report_id: str | None
    new: bool


@dataclass(frozen=True)
class MachineInfo:
    """A machine of ``GET /machines``."""

    machine_id: int
    name: str
    in_library: bool
    sha256: str


class FleetClient:
    """The server's API for one caller (its bearer token); share the httpx client between many."""

    def __init__(
        self, http: httpx.AsyncClient, token: str, *, retry: RetryPolicy | None = None,
        seed: int | None = None, observer: Observer | None = None,
    ) -> None:  # fmt: skip
        self.http, self.retry = http, retry or RetryPolicy()
        self._headers = {"Authorization": f"Bearer {token}"}
        self._rng = random.Random(seed)
        self._observer = observer
        self._machines: dict[int, tuple[str, dict[str, Any]]] = {}
        self.retries = 0
        self.last_error: str | None = None
        """The last network error seen (for reports of what went wrong)."""

    async def _send(
        self, method: str, path: str, *, route: str | None = None, json: Any = None,
        params: dict[str, Any] | None = None, headers: dict[str, str] | None = None,
        retry: RetryPolicy | None = None,
    ) -> httpx.Response:  # fmt: skip
        policy = retry or self.retry
        first = time.monotonic()
        attempt = 0
        while True:
            t0 = time.perf_counter()
            try:
                r = await self.http.request(
                    method, path, json=json, params=params,
                    headers={**self._headers, **(headers or {})},
                )  # fmt: skip
            except httpx.TransportError as exc:
                self._observe(route or path, 0, time.perf_counter() - t0, exc)
                if not retryable_error(exc) or time.monotonic() - first > policy.give_up_s:
                    raise ApiError(0, "network", f"{method} {path}: {exc!r}") from exc
                wait = policy.delay(attempt, self._rng)
            else:
                self._observe(route or path, r.status_code, time.perf_counter() - t0)
                if not retryable_status(r.status_code):
                    if r.status_code >= 400:
                        raise _error(r)
                    return r
                if time.monotonic() - first > policy.give_up_s:
                    raise _error(r)
                wait = policy.delay(attempt, self._rng, retry_after_s(r))
            attempt += 1
            self.retries += 1
            await asyncio.sleep(wait)

    def _observe(
        self, route: str, status: int, seconds: float, exc: Exception | None = None
    ) -> None:
        if exc is not None:
            self.last_error = repr(exc)
        if self._observer is not None:
            self._observer(route, status, seconds)

    # -- robots ---------------------------------------------------------------------------------
    async def recommend(self, room_id: str) -> Decision:
        """The next machine for a room (the decision is stored before it is returned)."""
        r = await self._send("POST", "/recommend", json={"room_id": room_id})
        return Decision(**r.json())

    async def report(self, decision_id: str, coverage: float) -> StoredTrial:
        """Report the coverage a decision's run measured (idempotent)."""
        r = await self._send(
            "POST", "/report", json={"decision_id": decision_id, "coverage": coverage}
        )
        return StoredTrial(**r.json(), new=r.status_code == 201)

    async def report_own(
        self, room_id: str, machine_id: int, coverage: float, report_id: str
    ) -> StoredTrial:
        """Report a run of a machine the robot chose itself (idempotent by ``report_id``)."""
        body = {"room_id": room_id, "machine_id": machine_id, "coverage": coverage,
                "report_id": report_id}  # fmt: skip
        r = await self._send("POST", "/report", json=body)
        return StoredTrial(**r.json(), new=r.status_code == 201)

    async def machine(self, machine_id: int) -> dict[str, Any]:
        """A machine's document, fetched once and then revalidated by its ETag."""
        cached = self._machines.get(machine_id)
        headers = {"If-None-Match": cached[0]} if cached else None
        r = await self._send(
            "GET", f"/machines/{machine_id}", route="/machines/{id}", headers=headers
        )
        if r.status_code == 304 and cached is not None:
            return cached[1]
        doc: dict[str, Any] = r.json()
        self._machines[machine_id] = (r.headers.get("ETag", ""), doc)
        return doc

    async def machines(self, library: bool | None = None) -> list[MachineInfo]:
        """The server's machines (``library=True``: the columns of R)."""
        params: dict[str, Any] = {"limit": 1000}
        if library is not None:
            params["library"] = str(library).lower()
        out: list[MachineInfo] = []
        while True:
            r = await self._send("GET", "/machines", params={**params, "offset": len(out)})
            page = [MachineInfo(**m) for m in r.json()]
            out += page
            if len(page) < params["limit"]:
                return out

    async def health(self, give_up_s: float = 10.0) -> None:
        """Wait until the server answers ``/health`` (ApiError after ``give_up_s``)."""
        await self._send("GET", "/health", retry=RetryPolicy(self.retry.base_s, 1.0, give_up_s))

    # -- operators ------------------------------------------------------------------------------
    async def create_room(
        self, room_id: str, *, strategy: str | None = None, meta: dict[str, Any] | None = None,
        exist_ok: bool = False,
    ) -> dict[str, Any]:  # fmt: skip
        """Register a fleet room (``exist_ok``: a room of that name is fine too)."""
        body = {"room_id": room_id, "strategy": strategy, "meta": meta or {}}
        try:
            r = await self._send("POST", "/rooms", json=body)
        except ApiError as exc:
            if exc.status == 409 and exist_ok:
                return await self.room(room_id)
            raise
        result: dict[str, Any] = r.json()
        return result

    async def room(self, room_id: str) -> dict[str, Any]:
        """A room: its strategy, history, measured machines and best estimate."""
        r = await self._send("GET", f"/rooms/{room_id}", route="/rooms/{id}")
        result: dict[str, Any] = r.json()
        return result

    async def create_token(self, role: str, room_ids: list[str] | None = None) -> str:
        """A new token (a robot's is bound to ``room_ids``)."""
        r = await self._send("POST", "/tokens", json={"role": role, "room_ids": room_ids or []})
        return str(r.json()["token"])

    async def stats(self) -> dict[str, Any]:
        """Fleet statistics."""
        result: dict[str, Any] = (await self._send("GET", "/stats")).json()
        return result


def _error(r: httpx.Response) -> ApiError:
    try:
        body = r.json()
        return ApiError(r.status_code, str(body.get("code", "error")), str(body.get("detail", "")))
    except ValueError:
        return ApiError(r.status_code, "error", r.text[:200])
