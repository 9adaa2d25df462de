"""The load generator: robots that skip the simulation hammer ``/recommend`` and ``/report``.

Each robot's runs' coverages are drawn from a Beta distribution, and every attempt is timed.
``loadtest`` (``fleetrec loadtest``, ``fleetrec bench load``) gives each robot a room of its own
through the operators' API and at the end counts the trials the server stored, room by room,
against the reports it acknowledged. ``closed_loop`` (``fleetrec bench server`` without wrk)
drives robots of rooms and tokens it is given, or the bare echo, for a time after a warm-up.
"""

from __future__ import annotations

import asyncio
import random
import time
import uuid
from collections.abc import Awaitable, Callable, Sequence
from functools import partial
from typing import Any, Literal

import httpx
import numpy as np

from formats import RecommendResponse, derive_seed
from robot_client.api import ApiError, FleetClient, Observer
from robot_client.outbox import MemoryOutbox
from robot_client.retry import RetryPolicy
from robot_client.robot import Robot, RunFn

Step = Callable[[], Awaitable[Any]]
"""One request or trial of a client."""


class Timings:
    """Every attempt's route, status and seconds."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, int, float]] = []

    def __call__(self, route: str, status: int, seconds: float) -> None:
        self.rows.append((route, status, seconds))

    def summary(self, seconds: float) -> dict[str, Any]:
        """Requests, their rate, latency percentiles (ms) and the failed attempts."""
        ok = np.array([s for _, st, s in self.rows if 200 <= st < 400]) * 1000
        failed = [st for _, st, _ in self.rows if st == 0 or st >= 400]
        by_status: dict[str, int] = {}
        for st in failed:
            key = "network" if st == 0 else str(st)
            by_status[key] = by_status.get(key, 0) + 1
        pct = (lambda q: round(float(np.percentile(ok, q)), 3)) if ok.size else (lambda q: None)
        routes: dict[str, dict[str, Any]] = {}
        for route in sorted({r for r, _, _ in self.rows}):
            lat = np.array([s for r, st, s in self.rows if r == route and 200 <= st < 400]) * 1000
            routes[route] = {
                "requests": int(sum(1 for r, _, _ in self.rows if r == route)),
                "p50_ms": round(float(np.percentile(lat, 50)), 3) if lat.size else None,
                "p99_ms": round(float(np.percentile(lat, 99)), 3) if lat.size else None,
            }
        return {
            "requests": len(self.rows), "rps": round(len(self.rows) / seconds, 1),
            "p50_ms": pct(50), "p90_ms": pct(90), "p99_ms": pct(99),
            "max_ms": round(float(ok.max()), 3) if ok.size else None,
            "errors": len(failed), "errors_by_status": by_status, "routes": routes,
        }  # fmt: skip


async def _gather_bounded(jobs: list[Any], limit: int) -> list[Any]:
    gate = asyncio.Semaphore(limit)

    async def one(job: Any) -> Any:
        async with gate:
            return await job

    return list(await asyncio.gather(*(one(j) for j in jobs)))


def _beta_runs(rng: random.Random) -> RunFn:
    """A robot's runs that skip the simulation: coverages drawn from Beta(2, 5)."""

    async def draw(_: RecommendResponse, __: dict[str, Any]) -> float:
        return round(rng.betavariate(2.0, 5.0), 4)

    return draw


async def _hammer(
    step: Step, deadline: float, rng: random.Random, *, start_s: float = 0.0, pace_s: float = 0.0
) -> int:
    """Repeat ``step`` until ``deadline`` (monotonic); how many times the server refused it.

    The first step waits uniform(0, ``start_s``) (no thundering herd); ``pace_s`` > 0: an
    exponential time of that mean between steps (the robot's cleaning run).
    """
    failed = 0
    await asyncio.sleep(rng.uniform(0, start_s))
    while time.monotonic() < deadline:
        try:
            await step()
        except ApiError:  # refused, or given up after retries: counted, the robot goes on
            failed += 1
        if pace_s > 0:
            left = deadline - time.monotonic()
            await asyncio.sleep(max(0.0, min(rng.expovariate(1.0 / pace_s), left)))
    return failed


async def run_load_test(
    http: httpx.AsyncClient, operator_token: str, clients: int, duration_s: float, *,
    seed: int = 0, name: str | None = None, retry: RetryPolicy | None = None,
    robot_http: Sequence[httpx.AsyncClient] = (), pace_s: float = 0.0,
) -> dict[str, Any]:  # fmt: skip
    """Run ``clients`` robots for ``duration_s`` seconds; the figures as a JSON-ready dict.

    ``http`` serves the operator's calls and, unless ``robot_http`` is given, the robots'; with
    ``robot_http`` the robots are dealt out over those clients in turn (httpx's connection pool
    gets slow past a few hundred connections, so a thousand robots want several pools).
    ``pace_s`` > 0: a robot waits an exponential time of that mean between its trials (its
    cleaning run); 0: it asks again at once, which is the hardest load.
    """
    name = name or f"load-{uuid.uuid4().hex[:6]}"
    op = FleetClient(http, operator_token, retry=retry)
    await op.health()
    rooms = [f"{name}-{i:05d}" for i in range(clients)]
    await _gather_bounded([op.create_room(r) for r in rooms], 16)
    tokens = await _gather_bounded([op.create_token("robot", [r]) for r in rooms], 16)
    timings = Timings()
    pools = list(robot_http) or [http]
    rng = random.Random(derive_seed(seed, "load-runs"))
    robots = [
        Robot(FleetClient(pools[i % len(pools)], tok, retry=retry, observer=timings), room,
              _beta_runs(rng), MemoryOutbox(), trials=0, fetch_machines=False)
        for i, (room, tok) in enumerate(zip(rooms, tokens, strict=True))
    ]  # fmt: skip
    t0 = time.monotonic()
    start = pace_s if pace_s > 0 else min(1.0, duration_s / 10)
    failed = sum(await asyncio.gather(*(
        _hammer(r.step, t0 + duration_s, rng, start_s=start, pace_s=pace_s) for r in robots
    )))  # fmt: skip
    seconds = time.monotonic() - t0
    acked = {d for r in robots for d, _, _ in r.log.acked}
    stored: list[str | None] = []
    for room in await _gather_bounded([op.room(r) for r in rooms], 16):
        stored += [t.decision_id for t in room.history]
    out = timings.summary(seconds)
    out.update(
        clients=clients, seconds=round(seconds, 3), failed=failed, reports_acked=len(acked),
        reports_stored=len(stored), lost=len(acked - set(stored)),
        stored_twice=len(stored) - len(set(stored)), retries=sum(r.client.retries for r in robots),
        rooms_prefix=name, pace_s=pace_s,
        network_errors=sorted({r.client.last_error for r in robots if r.client.last_error})[:5],
    )  # fmt: skip
    return out


async def _echo(http: httpx.AsyncClient, room_id: str, observe: Observer) -> None:
    """One ``POST /echo`` of the bare echo app, timed."""
    t0 = time.perf_counter()
    try:
        r = await http.post("/echo", json={"room_id": room_id, "coverage": 0.5})
    except httpx.TransportError:
        observe("/echo", 0, time.perf_counter() - t0)
        return
    observe("/echo", r.status_code, time.perf_counter() - t0)


async def closed_loop(
    base: str, mode: Literal["trial", "echo"], robots: Sequence[tuple[str, str]], seconds: float,
    *, ask_next: bool = True,
) -> dict[str, Any]:  # fmt: skip
    """One client per (room, robot token), in a loop for ``seconds`` after a warm-up.

    ``trial``: each is a robot of its room (a report that brings the next decision; with
    ``ask_next=False`` recommend, then report); ``echo``: each posts to the bare echo app at
    ``base``. The figures of ``Timings``, with the trials reported and their rate.
    """
    timings = Timings()
    rng = random.Random(derive_seed(0, "load-runs"))
    n = len(robots)
    limits = httpx.Limits(max_connections=n, max_keepalive_connections=n)
    async with httpx.AsyncClient(base_url=base, timeout=30, limits=limits) as http:
        steps: list[Step] = [
            Robot(FleetClient(http, token, observer=timings), room, _beta_runs(rng),
                  MemoryOutbox(), trials=0, fetch_machines=False, ask_next=ask_next).step
            if mode == "trial" else partial(_echo, http, room, timings)
            for room, token in robots
        ]  # fmt: skip
        warm_up = time.monotonic() + min(1.0, seconds / 5)
        await asyncio.gather(*(_hammer(step, warm_up, rng) for step in steps))
        timings.rows.clear()
        t0 = time.monotonic()
        failed = sum(await asyncio.gather(*(_hammer(step, t0 + seconds, rng) for step in steps)))
        wall = time.monotonic() - t0
    trials = sum(1 for route, st, _ in timings.rows if route == "/report" and 200 <= st < 300)
    out = timings.summary(wall)
    out.update(mode=mode, clients=n, seconds=round(wall, 3), failed=failed, trials=trials,
               trials_per_s=round(trials / wall, 1))  # fmt: skip
    return out
