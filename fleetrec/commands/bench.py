"""``fleetrec bench ...``: benchmarks that print figures (JSON with ``--json``)."""

from __future__ import annotations

import argparse
import json

from fleetrec.options import (
    Parser,
    Unset,
    database_url,
    names_list,
    non_negative_float,
    positive_float,
    positive_int,
    positive_int_list,
    shared,
)

ENGINES = ("sqlite", "postgresql")
PG_ADMIN = "postgresql://postgres@127.0.0.1:5432/postgres"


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


def _cli(args: argparse.Namespace) -> int:
    from fleetrec.bench_cli import bench_cli

    out = bench_cli(repeats=args.repeats)
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"--help {out['help_s']:.3f} s, slowest COMMAND --help "
            f"{out['command_help_max_s']:.3f} s, simulate (one run, warm cache) "
            f"{out['simulate_one_run_s']:.3f} s, load {out['load_average_1min']:.1f}"
        )
    return 0


def _server(args: argparse.Namespace) -> int:
    from fleetrec.bench_server import bench_server

    out = bench_server(
        seconds=args.seconds, workers=args.workers, clients=args.clients, engines=args.engines,
        pg_admin=args.pg, generator=args.generator, loop=args.loop,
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
        for e in args.engines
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

    out = bench_knn(rooms=args.rooms, repeats=args.repeats)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{'rooms in R':>11}{'measured':>10}{'predict ms':>12}{'build s':>9}")
        for r in out["results"]:
            print(f"{r['rooms']:>11}{r['observed']:>10}{r['predict_ms']:>12.3f}"
                  f"{r['build_s']:>9.3f}")  # fmt: skip
    return 0


def _ui(args: argparse.Namespace) -> int:
    from fleetrec.bench_ui import bench_ui

    out = bench_ui(repeats=args.repeats, url=args.db, trials=args.trials)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{'page':<48}{'median ms':>10}{'p95 ms':>8}{'first ms':>10}{'statements':>11}")
        for r in out["pages"]:
            print(
                f"{r['page']:<48}{r['median_ms']:>10.1f}{r['p95_ms']:>8.1f}"
                f"{r['first_ms']:>10.1f}{r['statements']:>11}"
            )
    return 0 if all(r["p95_ms"] < out["goal_ms"] for r in out["pages"]) else 1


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


def _databases(engines: str) -> Parser:
    p = Parser(add_help=False)
    p.add_argument("--engines", type=names_list(*ENGINES), default=engines, metavar="LIST",
                   help=f"databases, among {','.join(ENGINES)}")  # fmt: skip
    p.add_argument("--pg", type=database_url, default=PG_ADMIN, metavar="URL",
                   help="PostgreSQL server to create the benchmark database on")  # fmt: skip
    return p


def _repeats(default: int, what: str) -> Parser:
    p = Parser(add_help=False)
    p.add_argument("--repeats", type=positive_int, default=default, help=what)
    return p


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``bench`` group."""
    group = sub.add_parser("bench", help="benchmarks")
    bs = group.add_subparsers(dest="bench_command", required=True, metavar="TARGET")
    p = bs.add_parser("sim", help="simulator speed: a standard 300x180 room, 20 machines, 10 min",
                      parents=[_repeats(5, "runs per machine"), *shared("json")])  # fmt: skip
    p.add_argument("--parallel-runs", type=positive_int, default=400,
                   help="runs for the all-cores rate")  # fmt: skip
    p.set_defaults(run=_sim)
    p = bs.add_parser(
        "cli",
        help="start-up: --help of every command, one simulate run",
        parents=[_repeats(5, "fresh processes per figure"), *shared("json")],
    )
    p.set_defaults(run=_cli)
    p = bs.add_parser("server", help="a robot trial against a bare echo on uvicorn, side by side",
                      parents=[_databases("sqlite,postgresql"), *shared("json")])  # fmt: skip
    p.add_argument("--seconds", type=positive_float, default=5.0, help="load per configuration")
    p.add_argument("--workers", type=positive_int_list, default="1,2", metavar="LIST",
                   help="server processes to try")  # fmt: skip
    p.add_argument("--clients", type=positive_int_list, default="1,16,64", metavar="LIST",
                   help="concurrent clients")  # fmt: skip
    p.add_argument(
        "--generator", choices=("auto", "wrk", "python"), default="auto",
        help="load generator: wrk if installed (Debian package wrk), else our Python one",
    )  # fmt: skip
    p.add_argument(
        "--loop",
        choices=("asyncio", "uvloop"),
        default="asyncio",
        help="uvicorn event loop of both servers (asyncio: as fleetrec serve)",
    )
    p.set_defaults(run=_server)
    p = bs.add_parser("knn", help="the kNN's prediction time as R grows",
                      parents=[_repeats(20, "calls per figure"), *shared("json")])  # fmt: skip
    p.add_argument("--rooms", type=positive_int_list, default="1000,10000,100000",
                   metavar="LIST", help="rows of R to try")  # fmt: skip
    p.set_defaults(run=_knn)
    p = bs.add_parser(
        "reload", help="reading R's fleet part: summed from the trials against the aggregates",
        parents=[_repeats(5, "reads of each kind"), *shared("json")],
    )  # fmt: skip
    p.add_argument("--fleet-rooms", type=positive_int, default=10_000, help="fleet rooms")
    p.add_argument("--trials", type=positive_int, default=1_000_000, help="trials")
    p.set_defaults(run=_reload)
    p = bs.add_parser("load", help="fleetrec loadtest against fleetrec serve on a fresh database",
                      parents=[_databases("postgresql,sqlite"), *shared("json")])  # fmt: skip
    p.add_argument("--clients", type=positive_int, default=1000, help="robots")
    p.add_argument("--seconds", type=positive_float, default=60.0, help="seconds of load")
    p.add_argument("--workers", type=positive_int, default=2, help="server processes")
    p.add_argument("--pace", type=non_negative_float, default=0.0, metavar="S",
                   help="mean seconds between a robot's trials (0: as fast as served)")  # fmt: skip
    p.set_defaults(run=_load)
    p = bs.add_parser(
        "ui", help="the console's pages on a paper-sized database (1,000+526+1,000 rooms)",
        parents=[_repeats(15, "requests per page"), *shared("json")],
    )  # fmt: skip
    p.add_argument("--trials", type=positive_int, default=300_000, help="fleet trials")
    p.add_argument("--db", metavar="URL", type=database_url, help="an empty database to fill",
                   default=Unset("a temporary SQLite file"))  # fmt: skip
    p.set_defaults(run=_ui)
