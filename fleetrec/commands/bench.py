"""``fleetrec bench ...``: benchmarks that print figures (JSON with ``--json``)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from fleetrec.options import (
    Commands,
    Parser,
    Unset,
    UsageError,
    command_group,
    database_url,
    names_list,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    positive_int_list,
    shared,
)

ENGINES = ("sqlite", "postgresql")
PG_ADMIN = "postgresql://postgres@127.0.0.1:5432/postgres"


def _show(args: argparse.Namespace, out: dict[str, Any],
          lines: Callable[[dict[str, Any]], Iterator[str]]) -> None:  # fmt: skip
    print(json.dumps(out) if args.json else "\n".join(lines(out)))


def _table(
    columns: Sequence[tuple[str, str, str]], rows: Iterable[dict[str, Any]]
) -> Iterator[str]:
    """A fixed-width table: the titles, then a line per row. A column is (title, key, format); the
    title takes the format's part before the precision, its alignment and width (``">12.3f"``:
    ``">12"``)."""
    yield "".join(f"{title:{fmt.split('.')[0]}}" for title, _, fmt in columns)
    for r in rows:
        yield "".join(f"{r[key]:{fmt}}" for _, key, fmt in columns)


def _sim(args: argparse.Namespace) -> int:
    from fleetrec.bench.sim import bench_sim

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield (f"{out['ms_per_run']:.3f} ms per 10-minute run (median of {out['runs']}), "
               f"{out['ticks_per_s']:.3g} ticks/s, {out['runs_per_s_all_cores']:.0f} runs/s on "
               f"{out['cores']} cores, compile {out['compile_s']:.2f} s")  # fmt: skip

    _show(args, bench_sim(repeats=args.repeats, parallel_runs=args.parallel_runs), lines)
    return 0


def _cli(args: argparse.Namespace) -> int:
    from fleetrec.bench.cli import bench_cli

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield (f"--help {out['help_s']:.3f} s, slowest COMMAND --help "
               f"{out['command_help_max_s']:.3f} s, simulate (one run, warm cache) "
               f"{out['simulate_one_run_s']:.3f} s, load "
               f"{out['load_average_1min']:.1f}")  # fmt: skip

    _show(args, bench_cli(repeats=args.repeats), lines)
    return 0


def _server(args: argparse.Namespace) -> int:
    from fleetrec.bench.server import bench_server

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield (f"{'engine':<11}{'workers':>8}{'clients':>8}{'trials/s':>10}{'req/s':>8}{'p50':>7}"
               f"{'p99':>7} | {'echo/s':>7}{'p50':>7}{'p99':>7}")  # fmt: skip
        for r in out["results"]:
            t, e = r["trial"], r["echo"]
            yield (f"{r['engine']:<11}{r['workers']:>8}{r['clients']:>8}{t['trials_per_s']:>10.0f}"
                   f"{t['rps']:>8.0f}{t['p50_ms']:>7.1f}{t['p99_ms']:>7.1f} | {e['rps']:>7.0f}"
                   f"{e['p50_ms']:>7.1f}{e['p99_ms']:>7.1f}")  # fmt: skip

    out = bench_server(
        seconds=args.seconds, workers=args.workers, clients=args.clients, engines=args.engines,
        pg_admin=args.pg, generator=args.generator, loop=args.loop,
        round_trips=args.round_trips, profile=args.profile,
    )  # fmt: skip
    _show(args, out, lines)
    return 0


def _load(args: argparse.Namespace) -> int:
    from fleetrec.bench.server import bench_load

    def lines(out: dict[str, Any]) -> Iterator[str]:
        for r in out["results"]:
            yield (f"{r['engine']:<11} {r['clients']} clients, {r['workers']} workers: "
                   f"{r['rps']:.0f} req/s, p50 {r['p50_ms']} ms, p99 {r['p99_ms']} ms, "
                   f"errors {r['errors']}, acked {r['reports_acked']}, stored "
                   f"{r['reports_stored']}, lost {r['lost']}")  # fmt: skip

    if args.generator == "wrk" and args.pace:
        raise UsageError("--pace needs --generator python (wrk's robots are unpaced)")
    if args.generator == "wrk" and (args.db or args.profile or args.console):
        raise UsageError("--db, --profile and --console need --generator python")
    if args.crawler_nice is not None and not args.console:
        raise UsageError("--crawler-nice needs --console")
    results = [
        bench_load(engine_name=e, clients=args.clients, seconds=args.seconds,
                   workers=args.workers, pg_admin=args.pg, pace_s=args.pace,
                   generator=args.generator, source=args.db, profile=args.profile,
                   console=args.console, console_worker=args.console_worker,
                   crawler_nice=args.crawler_nice)
        for e in args.engines
    ]  # fmt: skip
    _show(args, {"results": results}, lines)
    return 0 if all(r["lost"] == 0 for r in results) else 1


def _managers(args: argparse.Namespace) -> int:
    from fleetrec.bench.managers import bench_managers

    def lines(out: dict[str, Any]) -> Iterator[str]:
        for r in out["results"]:
            for manager, m in r["medians"].items():
                yield (f"{r['engine']:<11}{manager:<9} {m['trials_per_s']} trials/s (p99 "
                       f"{m['p99_ms']} ms), fewest connections on a worker "
                       f"{m['least_connections_on_a_worker']}; worker killed: "
                       f"{m['kill_errors_seen']} errors, {m['kill_lost']} lost, back in "
                       f"{m['kill_replaced_s']} s; reload: {m['reload_errors_seen']} errors, "
                       f"{m['reload_lost']} lost")  # fmt: skip

    out = bench_managers(engines=args.engines, repeats=args.repeats, seconds=args.seconds,
                         clients=args.clients, workers=args.workers, pg_admin=args.pg)  # fmt: skip
    _show(args, out, lines)
    return 0


KNN_COLUMNS = (
    ("rooms in R", "rooms", ">11"), ("measured", "observed", ">10"),
    ("predict ms", "predict_ms", ">12.3f"), ("build s", "build_s", ">9.3f"),
)  # fmt: skip


def _knn(args: argparse.Namespace) -> int:
    from fleetrec.bench.knn import bench_knn, bench_knn_scale

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield from _table(KNN_COLUMNS, out["results"])
        if sc := out.get("scale"):
            yield (
                f"{sc['rooms']:,} rooms, {sc['candidates']} candidates, predictor "
                f"{sc['predictor_gb']} GB, build {sc['build_s']} s, load {sc['load_average']}"
            )
            for r in sc["results"]:
                yield (
                    f"{r['observed']:>4} measured: p50 {r['p50_ms']} ms, p99 {r['p99_ms']} ms, "
                    f"recall {r['recall']} (exact scan p50 {r['exact_scan']['p50_ms']} ms)"
                )
                if ph := r.get("phases_ms"):
                    yield (
                        f"      phases: pool {ph['pool']} ms, screen {ph['screen']} ms, "
                        f"rest {ph['rest']} ms ({ph['pool_rows']:.0f} rows screened)"
                    )
            for r in sc.get("sweep", []):
                yield (
                    f"{r['observed']:>4} measured, {r['candidates']} candidates: p50 "
                    f"{r['p50_ms']} ms, p99 {r['p99_ms']} ms, recall {r['recall']}"
                )
            d = sc["during_reload"]
            yield (
                f"during a reload ({d['reload_s']} s): p50 {d['during']['p50_ms']} ms, "
                f"p99 {d['during']['p99_ms']} ms (before: p99 {d['before']['p99_ms']} ms)"
            )

    out = bench_knn(rooms=args.rooms, repeats=args.repeats)
    if args.scale_rooms:
        out["scale"] = bench_knn_scale(rooms=args.scale_rooms, candidates=args.candidates)
    _show(args, out, lines)
    return 0


def _app(args: argparse.Namespace) -> int:
    from fleetrec.bench.app import bench_app

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield (f"POST /report (next): {out['report_us']} us, echo {out['echo_us']} us "
               f"({out['report_over_echo']}x), median of {out['requests']}")  # fmt: skip

    _show(args, bench_app(requests=args.requests), lines)
    return 0


UI_COLUMNS = (
    ("page", "page", "<48"), ("median ms", "median_ms", ">10.1f"), ("p95 ms", "p95_ms", ">8.1f"),
    ("first ms", "first_ms", ">10.1f"), ("statements", "statements", ">11"),
)  # fmt: skip


def _ui(args: argparse.Namespace) -> int:
    from fleetrec.bench.ui import bench_ui

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield from _table(UI_COLUMNS, out["pages"])

    if args.browser:
        return _ui_browser(args)
    out = bench_ui(repeats=args.repeats, url=args.db, trials=args.trials)
    _show(args, out, lines)
    return 0 if all(r["p95_ms"] < out["goal_ms"] for r in out["pages"]) else 1


BROWSER_COLUMNS = (
    ("page", "page", "<40"), ("cold server ms", "cold_server", ">15.1f"),
    ("cold load ms", "cold_load", ">13.1f"), ("warm server ms", "warm_server", ">15.1f"),
    ("warm load ms", "warm_load", ">13.1f"),
)  # fmt: skip


def _ui_browser(args: argparse.Namespace) -> int:
    from fleetrec.bench.ui_browser import bench_ui_browser

    def lines(out: dict[str, Any]) -> Iterator[str]:
        rows = [{"page": p["page"], **{f"{v}_{k.removesuffix('_ms')}": p[v][k]
                                       for v in ("cold", "warm") for k in ("server_ms", "load_ms")}}
                for p in out["pages"]]  # fmt: skip
        yield from _table(BROWSER_COLUMNS, rows)

    out = bench_ui_browser(trials=args.trials)
    _show(args, out, lines)
    budget = out["budget_ms"]
    return 0 if all(p["cold"]["load_ms"] <= budget for p in out["pages"]) else 1


def _reload(args: argparse.Namespace) -> int:
    from fleetrec.bench.reload import bench_reload

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield (f"R's fleet part, {out['fleet_rooms']} rooms and {out['trials']} trials: "
               f"{out['before_s']:.3f} s summed from the trials, {out['after_s']:.3f} s from "
               f"the kept aggregates ({out['speedup']}x)")  # fmt: skip

    out = bench_reload(fleet_rooms=args.fleet_rooms, trials=args.trials, repeats=args.repeats)
    _show(args, out, lines)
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


def _decide(args: argparse.Namespace) -> int:
    from fleetrec.bench.decide import PAPER_STRATEGIES, bench_decide

    def lines(out: dict[str, Any]) -> Iterator[str]:
        yield f"{'strategy':<12}{'kernels us':>11}{'numpy us':>10}{'same':>6}  (medians)"
        for name, r in out["strategies"].items():
            yield (f"{name:<12}{r['kernels']['median_us']:>11.1f}{r['numpy']['median_us']:>10.1f}"
                   f"{r['same_choices']!s:>6}")  # fmt: skip

    names = tuple(args.strategies.split(",")) if args.strategies else PAPER_STRATEGIES
    data = None
    if args.db:
        from fleetrec.commands.config import open_database
        from fleetrec.experiment.data import load_experiment_data

        with open_database(args.db) as engine:
            data = load_experiment_data(engine, args.test_rooms)
    out = bench_decide(names, test_rooms=args.test_rooms, data=data)
    _show(args, out, lines)
    return 0 if all(r["same_choices"] for r in out["strategies"].values()) else 1


def register(sub: Commands) -> None:
    """Add the ``bench`` group: every target prints one JSON object with ``--json``."""
    targets = command_group(sub, "bench", "benchmarks", metavar="TARGET")

    def target(name: str, text: str, run: Callable[[argparse.Namespace], int],
               *parents: Parser) -> argparse.ArgumentParser:  # fmt: skip
        p = targets.add_parser(name, help=text, parents=[*parents, *shared("json")])
        p.set_defaults(run=run)
        return p

    p = target("sim", "simulator speed: a standard 300x180 room, 20 machines, 10 min", _sim,
               _repeats(5, "runs per machine"))  # fmt: skip
    p.add_argument("--parallel-runs", type=positive_int, default=4000,
                   help="runs for the all-cores rate")  # fmt: skip
    target("cli", "start-up: --help of every command, one simulate run", _cli,
           _repeats(5, "fresh processes per figure"))  # fmt: skip
    p = target("server", "a robot trial against a bare echo on uvicorn, side by side", _server,
               _databases("sqlite,postgresql"))  # fmt: skip
    p.add_argument("--seconds", type=positive_float, default=5.0, help="load per configuration")
    p.add_argument("--workers", type=positive_int_list, default="1,2", metavar="LIST",
                   help="server processes to try")  # fmt: skip
    p.add_argument("--clients", type=positive_int_list, default="1,16,64", metavar="LIST",
                   help="concurrent clients")  # fmt: skip
    p.add_argument(
        "--generator", choices=("auto", "wrk", "python"), default="auto",
        help="load generator: wrk if installed (Debian package wrk), else our Python one",
    )  # fmt: skip
    p.add_argument("--loop", choices=("asyncio", "uvloop"), default="asyncio",
                   help="uvicorn event loop of both servers (asyncio: as serve)")  # fmt: skip
    p.add_argument("--round-trips", type=int, choices=(1, 2), default=1,
                   help="requests per trial: 1, a report asks for the next decision; 2, "
                   "recommend then report (a client that ignores next)")  # fmt: skip
    p.add_argument(
        "--profile",
        action="store_true",
        help="py-spy the server's workers under the most clients (needs ptrace)",
    )
    p = target("managers", "the workers under the own supervisor and under gunicorn, alternating",
               _managers, _databases("postgresql,sqlite"),
               _repeats(3, "alternating runs of each manager"))  # fmt: skip
    p.add_argument("--seconds", type=positive_float, default=10.0, help="each load")
    p.add_argument("--clients", type=positive_int, default=64, help="wrk connections")
    p.add_argument("--workers", type=positive_int, default=2, help="server processes")
    p = target("knn", "the kNN's prediction time as R grows", _knn,
               _repeats(20, "calls per figure"))  # fmt: skip
    p.add_argument("--rooms", type=positive_int_list, default="1000,10000,100000",
                   metavar="LIST", help="rows of R to try")  # fmt: skip
    p.add_argument(
        "--scale-rooms",
        type=non_negative_int,
        default=1_000_000,
        metavar="N",
        help="rows of a fleet-like R for the approximate index's run (0: none)",
    )
    p.add_argument(
        "--candidates",
        type=positive_int,
        default=32768,
        metavar="N",
        help="the index's candidates in that run (knn_candidates)",
    )
    p = target("reload", "reading R's fleet part: summed from the trials against the aggregates",
               _reload, _repeats(5, "reads of each kind"))  # fmt: skip
    p.add_argument("--fleet-rooms", type=positive_int, default=10_000, help="fleet rooms")
    p.add_argument("--trials", type=positive_int, default=1_000_000, help="trials")
    p = target("load", "fleetrec loadtest against fleetrec serve on a fresh database", _load,
               _databases("postgresql,sqlite"))  # fmt: skip
    p.add_argument("--clients", type=positive_int, default=1000, help="robots")
    p.add_argument("--seconds", type=positive_float, default=60.0, help="seconds of load")
    p.add_argument("--workers", type=positive_int, default=2, help="server processes")
    p.add_argument("--pace", type=non_negative_float, default=0.0, metavar="S",
                   help="mean seconds between a robot's trials (0: as fast as served)")  # fmt: skip
    p.add_argument(
        "--generator", choices=("python", "wrk"), default="python",
        help="python: fleetrec loadtest's robots (a token each, retries, outboxes); wrk: one "
        "connection per robot, unpaced, far lighter (Debian package wrk)",
    )  # fmt: skip
    p.add_argument("--db", metavar="URL", default=None,
                   help="serve a copy of this built database (a paper-scale one) in each engine, "
                   "instead of a fresh synthetic one")  # fmt: skip
    p.add_argument("--profile", action="store_true",
                   help="py-spy samples every server worker during the load")  # fmt: skip
    p.add_argument("--console", action="store_true",
                   help="the load twice on a cold server: the robots alone, then beside an "
                   "operator opening every console page and image")  # fmt: skip
    p.add_argument("--console-worker", action="store_true",
                   help="serve the console from a worker and port of its own (fleetrec serve "
                   "--console-port), where the operator opens it")  # fmt: skip
    p.add_argument("--crawler-nice", type=int, choices=range(20), default=None, metavar="N",
                   help="with --console: the operator's crawl in a process of its own at CPU "
                   "niceness N (on one machine it shares the cores, as a browser elsewhere "
                   "would not)")  # fmt: skip
    p = target("app", "the app's own time for a robot's report, in-process, against the echo's",
               _app)  # fmt: skip
    p.add_argument("--requests", type=positive_int, default=3000, help="calls of each")
    p = target("decide", "one decide() at the paper's R: the kernels against their numpy twin",
               _decide)  # fmt: skip
    p.add_argument("--strategies", default=Unset("the paper's eight"), metavar="LIST",
                   help="strategies, comma-separated")  # fmt: skip
    p.add_argument("--test-rooms", type=positive_int, default=3,
                   help="rooms of 300 trials per strategy")  # fmt: skip
    p.add_argument("--db", metavar="URL", type=database_url,
                   default=Unset("a synthetic R of 1,000 x 200"),
                   help="a built database: its R and its first test rooms' banks")  # fmt: skip
    p = target("ui", "the console's pages on a paper-sized database (1,000+526+1,000 rooms)",
               _ui, _repeats(15, "requests per page"))  # fmt: skip
    p.add_argument("--trials", type=positive_int, default=300_000, help="fleet trials")
    p.add_argument("--db", metavar="URL", type=database_url, help="an empty database to fill",
                   default=Unset("a temporary SQLite file"))  # fmt: skip
    p.add_argument("--browser", action="store_true",
                   help="each page's server and load time in Chromium, cold and warm (a "
                        "temporary SQLite file)")  # fmt: skip
