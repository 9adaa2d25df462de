"""``fleetrec fleet`` and ``fleetrec loadtest``: robots against a running server, over HTTP."""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fleetrec.commands.config import sim_options, sim_settings_from
from fleetrec.options import (
    Commands,
    Parser,
    Unset,
    existing_dir,
    http_url,
    non_negative_float,
    non_negative_int,
    out_dir,
    positive_float,
    positive_int,
    shared,
)

if TYPE_CHECKING:
    import httpx

KEEPALIVE_S = 30.0
"""Idle connections are closed by the robots before the server's keep-alive (75 s) runs out, so
that no request is sent on a connection the server is closing."""


def _http(server: str, connections: int) -> httpx.AsyncClient:
    import httpx

    limits = httpx.Limits(max_connections=connections, max_keepalive_connections=connections,
                          keepalive_expiry=KEEPALIVE_S)  # fmt: skip
    return httpx.AsyncClient(base_url=server, timeout=httpx.Timeout(60.0), limits=limits)


def print_fleet_table(rows: list[dict[str, Any]], out: Any = None) -> None:
    """Each room: strategy, trials, best machine so far, its mean, the regret (with a bank)."""
    out = out or sys.stdout
    print(f"{'room':<28}{'strategy':>12}{'trials':>8}{'best':>6}{'mean':>7}{'regret':>8}", file=out)
    for r in rows:
        best = "-" if r["best_machine_id"] is None else str(r["best_machine_id"])
        mean = "-" if r["best_mean"] is None else f"{r['best_mean']:.3f}"
        regret = "-" if r["regret"] is None else f"{r['regret']:.3f}"
        print(f"{r['room_id']:<28}{r['strategy']:>12}{r['trials']:>8}{best:>6}{mean:>7}"
              f"{regret:>8}", file=out)  # fmt: skip
    regrets = [r["regret"] for r in rows if r["regret"] is not None]
    if regrets:
        se = statistics.stdev(regrets) / len(regrets) ** 0.5 if len(regrets) > 1 else 0.0
        print(f"mean regret over {len(regrets)} rooms: {statistics.fmean(regrets):.3f} "
              f"(s.e. {se:.3f})", file=out)  # fmt: skip


async def _fleet(args: argparse.Namespace) -> dict[str, Any]:
    from tqdm import tqdm

    from robot_client import SimPool, fleet_maps, folder_fleet_rooms, generated_rooms, run_fleet

    name = args.name or f"fleet-{uuid.uuid4().hex[:6]}"
    if args.rooms:
        rooms = folder_fleet_rooms(args.rooms, args.robots, prefix=name)
    else:
        rooms = generated_rooms(args.robots, seed=args.room_seed, prefix=name)
    maps = fleet_maps(rooms)  # a file that is not a map: refused before the fleet starts
    print(f"fleet {name}: {len(rooms)} robots, {args.trials} trials each, on {args.server}",
          file=sys.stderr)  # fmt: skip
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    with (
        tqdm(total=len(rooms) * args.trials, desc="trials", unit="trial", file=sys.stderr,
             disable=args.quiet) as bar,
        SimPool(sim_settings_from(args), workers=workers) as sim,
    ):  # fmt: skip
        async with _http(args.server, max(8, args.concurrency)) as http:
            result = await run_fleet(
                http, args.token, rooms, args.trials, sim=sim, strategy=args.strategy,
                state_dir=Path(args.state) / name, concurrency=args.concurrency,
                bank_runs=args.bank_runs, seed=args.seed, on_trial=lambda *_: bar.update(),
                maps=maps,
            )  # fmt: skip
    out = {"name": name, **result.to_json()}
    for row, room in zip(out["rooms"], result.rooms, strict=True):
        row["regret"] = _regret(room.bank_best, room.coverages)
    return out


def _regret(best: float | None, coverages: list[float]) -> float | None:
    """A room's average accumulated fractional regret against its bank's best (with a bank)."""
    if best is None or not coverages:
        return None
    import numpy as np

    from fleetrec.experiment.stats import accumulated, fractional_regret

    return float(accumulated(fractional_regret(best, np.array(coverages)))[-1])


def _run_fleet(args: argparse.Namespace) -> int:
    import asyncio

    out = asyncio.run(_fleet(args))
    if args.json:
        print(json.dumps(out))
    else:
        print_fleet_table(out["rooms"])
        print(f"{out['acked']} reports acknowledged in {out['seconds']:.1f} s, "
              f"{out['retries']} retries")  # fmt: skip
    return 0


def _run_loadtest(args: argparse.Namespace) -> int:
    import asyncio

    from robot_client import run_load_test

    async def go() -> dict[str, Any]:
        shards = [_http(args.server, 50) for _ in range(-(-args.clients // 50))]
        try:
            async with _http(args.server, 16) as http:
                return await run_load_test(http, args.token, args.clients, args.duration,
                                      seed=args.seed, robot_http=shards,
                                      pace_s=args.pace)  # fmt: skip
        finally:
            for c in shards:
                await c.aclose()

    out = asyncio.run(go())
    if args.json:
        print(json.dumps(out))
    else:
        for k in ("requests", "rps", "p50_ms", "p99_ms", "errors", "reports_acked",
                  "reports_stored", "lost", "retries"):  # fmt: skip
            print(f"{k:>15}: {out[k]}")
    return 0 if out["lost"] == 0 else 1


def _server() -> Parser:
    p = Parser(add_help=False)
    p.add_argument("--server", required=True, metavar="URL", type=http_url,
                   help="the fleet server's base URL")  # fmt: skip
    p.add_argument("--token", required=True, help="an operator token (fleetrec tokens create)")
    return p


def register(sub: Commands) -> None:
    """Add ``fleet`` and ``loadtest``."""
    p = sub.add_parser(
        "fleet", help="run a fleet of simulated robots against a server",
        parents=[_server(), *shared("seed", "workers", "quiet", "json"), sim_options()],
    )  # fmt: skip
    p.add_argument("--robots", type=positive_int, default=8, help="robots, one per room")
    p.add_argument("--trials", type=positive_int, default=20, help="trials per robot")
    p.add_argument("--rooms", metavar="DIR", type=existing_dir, default=Unset("generated ones"),
                   help="rooms of a folder")  # fmt: skip
    p.add_argument("--room-seed", type=non_negative_int, default=7, help="seed of generated rooms")
    p.add_argument("--concurrency", type=positive_int, default=64, help="trials at once")
    p.add_argument("--strategy", default=Unset("the server's"), help="strategy of the new rooms")
    p.add_argument(
        "--bank-runs", type=non_negative_int, default=0, metavar="N",
        help="run every library machine N times in each room to know its regret",
    )  # fmt: skip
    p.add_argument("--name", default=Unset("random"),
                   help="rooms are NAME-...; the same name and --state resume")  # fmt: skip
    p.add_argument("--state", default="fleetrec-fleet", metavar="DIR", type=out_dir,
                   help="robots' outboxes and banks")  # fmt: skip
    p.set_defaults(run=_run_fleet)
    p = sub.add_parser(
        "loadtest", help="many robots without simulation hammer a server",
        parents=[_server(), *shared("seed", "json")],
    )  # fmt: skip
    p.add_argument("--clients", type=positive_int, default=64, help="concurrent robots")
    p.add_argument("--duration", type=positive_float, default=10.0, help="seconds of load")
    p.add_argument(
        "--pace", type=non_negative_float, default=0.0, metavar="S",
        help="mean seconds a robot cleans between trials (0: no pause, the hardest load)",
    )  # fmt: skip
    p.set_defaults(run=_run_loadtest)
