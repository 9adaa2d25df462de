"""The typed client against the real app in-process: calls, ETag cache, errors, retries."""

from __future__ import annotations

import asyncio

import httpx
import pytest

from robot_client.api import ApiError, FleetClient
from robot_client.retry import RetryPolicy
from tests.robot_client.conftest import Server

FAST = RetryPolicy(base_s=0.001, cap_s=0.01, give_up_s=5.0)


def test_a_robots_calls_and_the_machine_cache(server: Server) -> None:
    async def go() -> None:
        seen: list[tuple[str, int]] = []
        async with server.http() as http:
            op = FleetClient(http, server.operator)
            await op.create_room("kitchen")
            again = await op.create_room("kitchen", exist_ok=True)
            assert again["room_id"] == "kitchen"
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
            assert (await bot.report(d.decision_id, 0.4)) == stored.__class__(
                **{**stored.__dict__, "new": False}
            )
            with pytest.raises(ApiError) as exc:
                await bot.report(d.decision_id, 0.9)
            assert exc.value.status == 409
            with pytest.raises(ApiError) as exc:
                await bot.recommend("elsewhere")
            assert exc.value.status in (403, 404)
            own = await bot.report_own("kitchen", d.machine_id, 0.3, "run-1")
            assert own.new
            assert not (await bot.report_own("kitchen", d.machine_id, 0.3, "run-1")).new
            assert len(await bot.machines(library=True)) == 10
            assert (await op.room("kitchen"))["trials"] == 2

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
                op = FleetClient(http, server.operator, retry=FAST, seed=1)
                await op.create_room("hall")
                assert op.retries == 5
                assert flaky.calls == 6
                broken = Flaky(inner, 10**6)
            async with httpx.AsyncClient(transport=broken, base_url="http://fleet") as http:
                quick = RetryPolicy(base_s=0.001, cap_s=0.01, give_up_s=0.05)
                with pytest.raises(ApiError) as exc:
                    await FleetClient(http, server.operator, retry=quick).stats()
                assert exc.value.status in (0, 503)

    asyncio.run(go())
