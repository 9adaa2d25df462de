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


def _load(args: argparse.Namespace) -> int:
    from fleetrec.bench_server import bench_load

    results = [
        bench_load(engine_name=e, clients=args.clients, seconds=args.seconds,
                   workers=args.workers, pg_admin=args.pg, pace_s=args.pace)
        for e in args.engines.split(",")
    ]  # fmt: skip
    if args.json:
        print(json.dumps({"results": results}))
    else:
        for r in results:
            print(f"{r['engine']:<11} {r['clients']} clients, {r['workers']} workers: "
                  f"{r['rps']:.0f} req/s, p50 {r['p50_ms']} ms, p99 {r['p99_ms']} ms, "
                  f"errors {r['errors']}, acked {r['reports_acked']}, stored "
                  f"{r['reports_stored']}, lost {r['lost']}")  # fmt: skip
    return 0 if all(r["lost"] == 0 for r in results) else 1


def _knn(args: argparse.Namespace) -> int:
    from fleetrec.bench_knn import bench_knn

    out = bench_knn(rooms=tuple(int(n) for n in args.rooms.split(",")), repeats=args.repeats)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{'rooms in R':>11}{'measured':>10}{'predict ms':>12}{'build s':>9}")
        for r in out["results"]:
            print(f"{r['rooms']:>11}{r['observed']:>10}{r['predict_ms']:>12.3f}"
                  f"{r['build_s']:>9.3f}")  # fmt: skip
    return 0


def _reload(args: argparse.Namespace) -> int:
    from fleetrec.bench_reload import bench_reload

    out = bench_reload(fleet_rooms=args.fleet_rooms, trials=args.trials, repeats=args.repeats)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"R's fleet part, {out['fleet_rooms']} rooms and {out['trials']} trials: "
              f"{out['before_s']:.3f} s summed from the trials, {out['after_s']:.3f} s from "
              f"the kept aggregates ({out['speedup']}x)")  # fmt: skip
    return 0 if out["same_means"] else 1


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
    p = bs.add_parser("knn", help="the kNN's prediction time as R grows")
    p.add_argument("--rooms", default="1000,10000,100000", help="rows of R to try")
    p.add_argument("--repeats", type=int, default=20, help="calls per figure (default: 20)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_knn)
    p = bs.add_parser(
        "reload", help="reading R's fleet part: summed from the trials against the aggregates"
    )
    p.add_argument("--fleet-rooms", type=int, default=10_000, help="fleet rooms (default: 10000)")
    p.add_argument("--trials", type=int, default=1_000_000, help="trials (default: 1000000)")
    p.add_argument("--repeats", type=int, default=5, help="reads of each kind (default: 5)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_reload)

    p = bs.add_parser("load", help="fleetrec loadtest against fleetrec serve on a fresh database")
    p.add_argument("--clients", type=int, default=1000, help="robots (default: 1000)")
    p.add_argument("--seconds", type=float, default=60.0, help="seconds of load (default: 60)")
    p.add_argument("--workers", type=int, default=2, help="server processes (default: 2)")
    p.add_argument("--engines", default="postgresql,sqlite", help="databases (default: both)")
    p.add_argument(
        "--pace", type=float, default=0.0, metavar="S",
        help="mean seconds between a robot's trials (default: 0, as fast as served)",
    )  # fmt: skip
    p.add_argument(
        "--pg", default="postgresql://postgres@127.0.0.1:5432/postgres",
        help="PostgreSQL server to create the benchmark database on",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_load)
