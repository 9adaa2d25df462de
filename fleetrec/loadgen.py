"""A closed-loop HTTP load generator: N clients, each a robot doing trials (or echoes) in a loop.

Runs in its own process (``python -m fleetrec.loadgen``) so that it shares no interpreter with the
server under test; prints one JSON object with requests, trials, rps, p50 and p99 latencies.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import sys
import time
from typing import Any

import httpx


async def _trial_loop(
    client: httpx.AsyncClient, room: str, headers: dict[str, str], stop: float, lat: list[float],
    counts: dict[str, int],
) -> None:  # fmt: skip
    while time.perf_counter() < stop:
        t0 = time.perf_counter()
        r = await client.post("/recommend", json={"room_id": room}, headers=headers)
        t1 = time.perf_counter()
        if r.status_code != 200:
            counts["errors"] += 1
            continue
        body = {"decision_id": r.json()["decision_id"], "coverage": round(random.random(), 4)}
        r2 = await client.post("/report", json=body, headers=headers)
        t2 = time.perf_counter()
        lat += [t1 - t0, t2 - t1]
        counts["requests"] += 2
        if r2.status_code in (200, 201):
            counts["trials"] += 1
        else:
            counts["errors"] += 1


async def _echo_loop(
    client: httpx.AsyncClient, room: str, headers: dict[str, str], stop: float, lat: list[float],
    counts: dict[str, int],
) -> None:  # fmt: skip
    while time.perf_counter() < stop:
        t0 = time.perf_counter()
        r = await client.post("/echo", json={"room_id": room, "coverage": 0.5})
        lat.append(time.perf_counter() - t0)
        counts["requests"] += 1
        if r.status_code != 200:
            counts["errors"] += 1


async def run_load(
    base: str, mode: str, clients: int, seconds: float, tokens: list[str]
) -> dict[str, Any]:
    """Drive ``clients`` concurrent loops for ``seconds``; return the figures."""
    lat: list[float] = []
    counts = {"requests": 0, "trials": 0, "errors": 0}
    loop = _trial_loop if mode == "trial" else _echo_loop
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=base, timeout=30, limits=limits) as client:
        rooms = [f"bench-{i % len(tokens)}" for i in range(clients)]
        heads = [{"Authorization": f"Bearer {tokens[i % len(tokens)]}"} for i in range(clients)]
        warm_stop = time.perf_counter() + min(1.0, seconds / 5)
        scratch = {"requests": 0, "trials": 0, "errors": 0}
        await asyncio.gather(
            *(loop(client, r, h, warm_stop, [], scratch) for r, h in zip(rooms, heads, strict=True))
        )
        t0 = time.perf_counter()
        stop = t0 + seconds
        await asyncio.gather(
            *(loop(client, r, h, stop, lat, counts) for r, h in zip(rooms, heads, strict=True))
        )
        wall = time.perf_counter() - t0
    q = statistics.quantiles(lat, n=100) if len(lat) >= 2 else [0.0] * 99
    return {
        "mode": mode, "clients": clients, "seconds": round(wall, 3), **counts,
        "rps": counts["requests"] / wall, "trials_per_s": counts["trials"] / wall,
        "p50_ms": q[49] * 1e3, "p99_ms": q[98] * 1e3,
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Command line of the generator process."""
    p = argparse.ArgumentParser(prog="python -m fleetrec.loadgen")
    p.add_argument("--base", required=True)
    p.add_argument("--mode", choices=("trial", "echo"), required=True)
    p.add_argument("--clients", type=int, required=True)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument(
        "--tokens", default="", help="robot tokens, comma-separated; client i uses room bench-i"
    )
    a = p.parse_args(argv)
    tokens = [t for t in a.tokens.split(",") if t] or ["none"]
    print(json.dumps(asyncio.run(run_load(a.base, a.mode, a.clients, a.seconds, tokens))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
