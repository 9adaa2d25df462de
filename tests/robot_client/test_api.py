"""The typed client against the real app in-process: calls, ETag cache, errors, retries."""

from __future__ import annotations

import asyncio

import httpx
import pytest

from robot_client.api import ApiError, FleetClient, Reported
from robot_client.retry import RetryPolicy
from tests.robot_client.world import Server

FAST = RetryPolicy(base_s=0.001, cap_s=0.01, give_up_s=5.0)


def test_a_robots_calls_and_the_machine_cache(server: Server) -> None:
    async def go() -> None:
        seen: list[tuple[str, int]] = []
        async with server.http() as http:
            op = FleetClient(http, server.operator)
            await op.create_room("kitchen")
            again = await op.create_room("kitchen", exist_ok=True)
            assert again.room_id == "kitchen"
            with pytest.raises(ApiError) as exc:
                await op.create_room("kitchen")
            assert (exc.value.status, exc.value.code) == (409, "conflict")
            token = await op.create_token("robot", ["kitchen"])
            bot = FleetClient(http, token, observer=lambda r, s, _: seen.append((r, s)))
            d = await bot.recommend("kitchen")
            assert d.trial == 1
            doc = await bot.machine(d.machine_id)
            assert doc["format"] == "fleetrec.machine/1"
            assert await bot.machine(d.machine_id) == doc
            assert ("/machines/{id}", 304) in seen  # revalidated, not fetched again
            stored = await bot.report(d.decision_id, 0.4)
            assert stored.new
            assert (stored.trial.decision_id, stored.trial.coverage) == (d.decision_id, 0.4)
            assert await bot.report(d.decision_id, 0.4) == Reported(stored.trial, new=False)
            with pytest.raises(ApiError) as exc:
                await bot.report(d.decision_id, 0.9)
            assert (exc.value.status, exc.value.code) == (409, "conflict")
            with pytest.raises(ApiError) as exc:
                await bot.recommend("elsewhere")  # a room that is not its own, and does not exist
            assert (exc.value.status, exc.value.code) == (403, "forbidden")
            own = await bot.report_own("kitchen", d.machine_id, 0.3, "run-1")
            assert own.new
            assert not (await bot.report_own("kitchen", d.machine_id, 0.3, "run-1")).new
            assert len(await bot.machines(library=True)) == 10
            assert (await op.room("kitchen")).trials == 2

    asyncio.run(go())


class Flaky(httpx.AsyncBaseTransport):
    """Fails the first ``n`` requests (network errors and 503s), then passes them on."""

    def __init__(self, inner: httpx.AsyncBaseTransport, n: int) -> None:
        self.inner, self.n, self.calls = inner, n, 0

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        self.calls += 1
        if self.calls <= self.n:
            if self.calls % 2:
                raise httpx.ConnectError("connection refused", request=request)
            return httpx.Response(503, json={"detail": "down", "code": "unavailable"})
        return await self.inner.handle_async_request(request)


def test_network_errors_and_5xx_are_retried_until_they_pass(server: Server) -> None:
    async def go() -> None:
        async with server.http() as plain:
            inner = plain._transport
            flaky = Flaky(inner, 5)
            async with httpx.AsyncClient(transport=flaky, base_url="http://fleet") as http:
                op = FleetClient(http, server.operator, retry=FAST)
                await op.create_room("hall")
                assert op.retries == 5
                assert flaky.calls == 6
        quick = RetryPolicy(base_s=0.001, cap_s=0.01, give_up_s=0.05)

        def down(request: httpx.Request) -> httpx.Response:
            return httpx.Response(503, json={"detail": "down", "code": "unavailable"})

        def unreachable(request: httpx.Request) -> httpx.Response:
            raise httpx.ConnectError("connection refused", request=request)

        for handler, status, code in ((down, 503, "unavailable"), (unreachable, 0, "network")):
            transport = httpx.MockTransport(handler)
            async with httpx.AsyncClient(transport=transport, base_url="http://fleet") as http:
                client = FleetClient(http, server.operator, retry=quick)
                with pytest.raises(ApiError) as exc:
                    await client.stats()
                assert (exc.value.status, exc.value.code) == (status, code)
                assert client.retries > 0

    asyncio.run(go())


def test_answers_with_fields_this_client_does_not_know_still_parse() -> None:
    decision = {"decision_id": "d-1", "room_id": "hall", "machine_id": 3, "trial": 1,
                "strategy": "neo", "predicted_coverage": 0.5, "score": None}  # fmt: skip
    trial = {"trial_id": 7, "room_id": "hall", "machine_id": 3, "coverage": 0.4,
             "decision_id": "d-1", "report_id": None}  # fmt: skip

    def newer_server(request: httpx.Request) -> httpx.Response:
        if request.url.path == "/recommend":
            return httpx.Response(200, json={**decision, "explanation": "a new field"})
        if request.url.path == "/report":
            return httpx.Response(201, json={**trial, "stored_at": "2030-01-01T00:00:00Z"})
        return httpx.Response(409, json={"detail": "no", "code": "conflict", "hint": "new"})

    async def go() -> None:
        transport = httpx.MockTransport(newer_server)
        async with httpx.AsyncClient(transport=transport, base_url="http://fleet") as http:
            bot = FleetClient(http, "token")
            d = await bot.recommend("hall")
            assert d.model_dump() == {**decision, "machine_sha256": None}  # an older server's
            stored = await bot.report(d.decision_id, 0.4)
            assert stored.new
            assert stored.trial.model_dump() == {**trial, "next": None}
            with pytest.raises(ApiError, match="409 conflict: no") as exc:
                await bot.room("hall")
            assert (exc.value.status, exc.value.code, exc.value.detail) == (409, "conflict", "no")

    asyncio.run(go())


def test_a_report_brings_the_next_decision_and_its_repeat_the_same_one(server: Server) -> None:
    async def go() -> None:
        async with server.http() as http:
            op = FleetClient(http, server.operator)
            token = await op.create_token("robot", ["porch"])
            bot = FleetClient(http, token)
            d = await bot.recommend("porch")
            first = await bot.report(d.decision_id, 0.4, next=True)
            assert first.new
            assert first.next is not None
            assert (first.next.room_id, first.next.trial) == ("porch", 2)
            assert first.next.machine_sha256 is not None
            again = await bot.report(d.decision_id, 0.4, next=True)  # the answer was lost
            assert not again.new
            assert again.next == first.next  # the same decision, not a new one
            plain = await bot.report(first.next.decision_id, 0.5)
            assert plain.next is None
            assert (await op.room("porch")).trials == 2

    asyncio.run(go())
