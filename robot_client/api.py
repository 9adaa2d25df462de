"""A typed client of the fleet server's HTTP API, over an injected ``httpx.AsyncClient``.

Give it a client with a ``base_url`` (a real server) or with ``httpx.ASGITransport`` (the app in
process, for tests). The bodies are ``formats.wire``'s models; answers are parsed ignoring fields
this client does not know, so a server that answers more breaks no robot.

Every request, whatever its method, is sent again after a network error or a 429 or 5xx answer,
after a jittered exponential backoff (``RetryPolicy``), until it passes or ``give_up_s`` have
passed; any other error raises ``ApiError`` with the server's code at once. What a repeat of a
request that did reach the server leaves behind:

- ``POST /report``: nothing. A report carries its decision id (or its report id), so a report
  stored twice is stored once; the repeat is answered 200 instead of 201. With ``next`` (one
  round trip per trial: the answer carries the room's next decision) the repeat is answered the
  same next decision as the first attempt (its id derives from the report).
- ``POST /recommend``: an open decision. If an attempt was stored but its answer was lost (a
  timeout, a dropped connection, a 5xx after the commit), the repeat makes a second decision and
  the robot runs that one. The first is never reported: it holds its trial number, so the room's
  trial numbers skip one (and the draw of the strategy keyed by the trial number moves on), and
  after ``FLEETREC_UI_QUIET_S`` the console lists it among the quiet robots' decisions. The room's
  history, summed from reports, is unchanged.
- ``POST /rooms``: a 409 for the repeat (``exist_ok=True`` takes the stored room); ``POST
  /tokens``: a second token, never used (an operator can revoke it). ``GET``: nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx
from tenacity import RetryCallState

from formats import (
    ErrorBody,
    MachineRead,
    RecommendRequest,
    RecommendResponse,
    ReportCreate,
    RoomMap,
    RoomRead,
    TokenRead,
    TrialRead,
    UserError,
)
from robot_client.retry import RetryPolicy, retry_after_s, retryable_status

Observer = Callable[[str, int, float], None]
"""Called after every attempt with (route, status, seconds); status 0 for a network error."""


class ApiError(UserError):
    """The server refused a request, or it kept failing until give-up (status 0: the network)."""

    def __init__(
        self, status: int, code: str, detail: str, retry_after: float | None = None
    ) -> None:
        super().__init__(
            f"{status} {code}: {detail}" if status else f"cannot reach the server: {detail}"
        )
        self.status, self.code, self.detail = status, code, detail
        self.retry_after = retry_after
        """The server's ``Retry-After``, in seconds, if it gave one."""

    @property
    def retryable(self) -> bool:
        """Whether the same request may pass later: a network error, a 429 or a 5xx."""
        return self.status == 0 or retryable_status(self.status)


@dataclass(frozen=True)
class Reported:
    """What ``POST /report`` answered: the trial; ``new`` is False if it was stored before."""

    trial: TrialRead
    new: bool

    @property
    def next(self) -> RecommendResponse | None:
        """The room's next decision, if it was asked for and the server made one."""
        return self.trial.next


def _retryable(error: BaseException) -> bool:
    return isinstance(error, ApiError) and error.retryable


def _retry_after(error: BaseException) -> float | None:
    return error.retry_after if isinstance(error, ApiError) else None


Documents = dict[str, dict[str, Any]]
"""Machine documents by the SHA-256 of their text (the server's ETag and ``machine_sha256``)."""


class FleetClient:
    """The server's API for one caller (its bearer token); share the httpx client between many.

    ``documents`` keeps machine documents by digest; robots that share one fetch each document
    once between them.
    """

    def __init__(
        self, http: httpx.AsyncClient, token: str, *, retry: RetryPolicy | None = None,
        observer: Observer | None = None, documents: Documents | None = None,
    ) -> None:  # fmt: skip
        self.http, self.retry = http, retry or RetryPolicy()
        self._headers = {"Authorization": f"Bearer {token}"}
        self._observer = observer
        self._machines: dict[int, tuple[str, dict[str, Any]]] = {}
        self.documents: Documents = {} if documents is None else documents
        self.retries = 0
        self.last_error: str | None = None
        """The last network error seen (for reports of what went wrong)."""

    async def _send(
        self, method: str, path: str, *, route: str | None = None, json: Any = None,
        params: dict[str, Any] | None = None, headers: dict[str, str] | None = None,
        retry: RetryPolicy | None = None,
    ) -> httpx.Response:  # fmt: skip
        loop = (retry or self.retry).retrying(_retryable, _retry_after, self._count_retry)
        sent = {**self._headers, **(headers or {})}
        response: httpx.Response = await loop(
            self._attempt, method, path, route or path, json, params, sent
        )
        return response

    async def _attempt(
        self, method: str, path: str, route: str, json: Any, params: dict[str, Any] | None,
        headers: dict[str, str],
    ) -> httpx.Response:  # fmt: skip
        t0 = time.perf_counter()
        try:
            r = await self.http.request(method, path, json=json, params=params, headers=headers)
        except httpx.TransportError as exc:
            self._observe(route, 0, time.perf_counter() - t0, exc)
            raise ApiError(0, "network", f"{method} {path}: {exc!r}") from exc
        self._observe(route, r.status_code, time.perf_counter() - t0)
        if r.status_code >= 400:
            raise _error(r)
        return r

    def _count_retry(self, _: RetryCallState) -> None:
        self.retries += 1

    def _observe(
        self, route: str, status: int, seconds: float, exc: Exception | None = None
    ) -> None:
        if exc is not None:
            self.last_error = repr(exc)
        if self._observer is not None:
            self._observer(route, status, seconds)

    # -- robots ---------------------------------------------------------------------------------
    async def recommend(self, room_id: str) -> RecommendResponse:
        """The next machine for a room (the decision is stored before it is returned)."""
        body = RecommendRequest(room_id=room_id).model_dump()
        r = await self._send("POST", "/recommend", json=body)
        return RecommendResponse.model_validate(r.json())

    async def report(self, decision_id: str, coverage: float, *, next: bool = False) -> Reported:
        """Report the coverage a decision's run measured (idempotent); ``next``: the answer
        carries the room's next decision too (``Reported.next``)."""
        return await self._report(
            ReportCreate(decision_id=decision_id, coverage=coverage, next=next)
        )

    async def report_own(
        self, room_id: str, machine_id: int, coverage: float, report_id: str
    ) -> Reported:
        """Report a run of a machine the robot chose itself (idempotent by ``report_id``)."""
        return await self._report(ReportCreate(
            room_id=room_id, machine_id=machine_id, coverage=coverage, report_id=report_id
        ))  # fmt: skip

    async def _report(self, report: ReportCreate) -> Reported:
        r = await self._send("POST", "/report", json=report.model_dump(exclude_defaults=True))
        return Reported(TrialRead.model_validate(r.json()), new=r.status_code == 201)

    async def machine(self, machine_id: int, sha256: str | None = None) -> dict[str, Any]:
        """A machine's document: with its digest (a decision's ``machine_sha256``) one kept is
        taken without a request; else fetched once and then revalidated by its ETag."""
        if sha256 is not None and sha256 in self.documents:
            return self.documents[sha256]
        cached = self._machines.get(machine_id)
        headers = {"If-None-Match": cached[0]} if cached else None
        r = await self._send(
            "GET", f"/machines/{machine_id}", route="/machines/{id}", headers=headers
        )
        if r.status_code == 304 and cached is not None:
            return cached[1]
        doc: dict[str, Any] = r.json()
        etag = r.headers.get("ETag", "")
        self._machines[machine_id] = (etag, doc)
        if etag.startswith('"') and etag.endswith('"') and len(etag) > 2:
            self.documents[etag[1:-1]] = doc
        return doc

    async def machines(self, library: bool | None = None) -> list[MachineRead]:
        """The server's machines (``library=True``: the columns of R)."""
        params: dict[str, Any] = {"limit": 1000}
        if library is not None:
            params["library"] = str(library).lower()
        out: list[MachineRead] = []
        while True:
            r = await self._send("GET", "/machines", params={**params, "offset": len(out)})
            page = [MachineRead.model_validate(m) for m in r.json()]
            out += page
            if len(page) < params["limit"]:
                return out

    async def health(self, give_up_s: float = 10.0) -> None:
        """Wait until the server answers ``/health`` (ApiError after ``give_up_s``)."""
        await self._send("GET", "/health", retry=RetryPolicy(self.retry.base_s, 1.0, give_up_s))

    # -- operators ------------------------------------------------------------------------------
    async def create_room(
        self, room_id: str, *, strategy: str | None = None, meta: dict[str, Any] | None = None,
        exist_ok: bool = False, room_map: RoomMap | None = None,
    ) -> RoomRead:  # fmt: skip
        """Register a fleet room, with its map if given (``exist_ok``: a room of that name is
        fine too)."""
        body = {"room_id": room_id, "strategy": strategy, "meta": meta or {}}
        if room_map is not None:
            body["map"] = room_map.model_dump()
        try:
            r = await self._send("POST", "/rooms", json=body)
        except ApiError as exc:
            if exc.status == 409 and exist_ok:
                return await self.room(room_id)
            raise
        return RoomRead.model_validate(r.json())

    async def room(self, room_id: str) -> RoomRead:
        """A room: its strategy, history, measured machines and best estimate."""
        r = await self._send("GET", f"/rooms/{room_id}", route="/rooms/{id}")
        return RoomRead.model_validate(r.json())

    async def create_token(self, role: str, room_ids: list[str] | None = None) -> str:
        """A new token (a robot's is bound to ``room_ids``)."""
        r = await self._send("POST", "/tokens", json={"role": role, "room_ids": room_ids or []})
        return TokenRead.model_validate(r.json()).token

    async def stats(self) -> dict[str, Any]:
        """Fleet statistics."""
        result: dict[str, Any] = (await self._send("GET", "/stats")).json()
        return result


def _error(r: httpx.Response) -> ApiError:
    after = retry_after_s(r) if retryable_status(r.status_code) else None
    try:
        body = ErrorBody.model_validate(r.json())
    except ValueError:
        return ApiError(r.status_code, "error", r.text[:200], after)
    return ApiError(r.status_code, body.code, body.detail, after)
