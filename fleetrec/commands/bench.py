"""``fleetrec bench ...``: benchmarks that print figures (JSON with ``--json``)."""

from __future__ import annotations

import argparse
import json


def _sim(args: argparse.Namespace) -> int:
    from fleetrec.bench_sim import bench_sim

    out = bench_sim(repeats=args.repeats, parallel_runs=args.parallel_runs)
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{out['ms_per_run']:.3f} ms per 10-minute run (median of {out['runs']}), "
            f"{out['ticks_per_s']:.3g} ticks/s, {out['runs_per_s_all_cores']:.0f} runs/s on "
            f"{out['cores']} cores, compile {out['compile_s']:.2f} s"
        )
    return 0


def _server(args: argparse.Namespace) -> int:
    from fleetrec.bench_server import bench_server

    out = bench_server(
        seconds=args.seconds, workers=tuple(int(w) for w in args.workers.split(",")),
        clients=tuple(int(c) for c in args.clients.split(",")),
        engines=tuple(args.engines.split(",")), pg_admin=args.pg, generator=args.generator,
        loop=args.loop,
    )  # fmt: skip
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{'engine':<11}{'workers':>8}{'clients':>8}{'trials/s':>10}{'req/s':>8}{'p50':>7}"
              f"{'p99':>7} | {'echo/s':>7}{'p50':>7}{'p99':>7}")  # fmt: skip
        for r in out["results"]:
            t, e = r["trial"], r["echo"]
            print(f"{r['engine']:<11}{r['workers']:>8}{r['clients']:>8}{t['trials_per_s']:>10.0f}"
                  f"{t['rps']:>8.0f}{t['p50_ms']:>7.1f}{t['p99_ms']:>7.1f} | {e['rps']:>7.0f}"
                  f"{e['p50_ms']:>7.1f}{e['p99_ms']:>7.1f}")  # fmt: skip
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``bench`` group."""
    group = sub.add_parser("bench", help="benchmarks")
    bs = group.add_subparsers(dest="bench_command", required=True, metavar="TARGET")
    p = bs.add_parser("sim", help="simulator speed: a standard 300x180 room, 20 machines, 10 min")
    p.add_argument("--repeats", type=int, default=5, help="runs per machine (default: 5)")
    p.add_argument(
        "--parallel-runs", type=int, default=400, help="runs for the all-cores rate (default: 400)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_sim)
    p = bs.add_parser("server", help="a robot trial against a bare echo on uvicorn, side by side")
    p.add_argument("--seconds", type=float, default=5.0, help="load per configuration (default: 5)")
    p.add_argument("--workers", default="1,2", help="server processes to try (default: 1,2)")
    p.add_argument("--clients", default="1,16,64", help="concurrent clients (default: 1,16,64)")
    p.add_argument("--engines", default="sqlite,postgresql", help="databases (default: both)")
    p.add_argument(
        "--pg", default="postgresql://postgres@127.0.0.1:5432/postgres",
        help="PostgreSQL server to create the benchmark database on",
    )  # fmt: skip
    p.add_argument(
        "--generator", choices=("auto", "wrk", "python"), default="auto",
        help="load generator: wrk if installed (Debian package wrk), else our Python one",
    )  # fmt: skip
    p.add_argument(
        "--loop", choices=("asyncio", "uvloop"), default="asyncio",
        help="uvicorn event loop of both servers (default: asyncio, as fleetrec serve)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_server)
