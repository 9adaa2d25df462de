"""``fleetrec build`` and ``fleetrec db upgrade|status|export``."""

from __future__ import annotations

import argparse
import json
import time

from fleetrec.options import add_sim_settings, sim_settings_from

BUILD_OPTIONS = (
    ("--train-rooms", "train_rooms", 1000, "training rooms (columns of R)"),
    ("--library-rooms", "library_rooms", 200, "training rooms that each give a machine"),
    ("--candidates", "candidates", 700, "random machines tried on each library room"),
    ("--test-rooms", "test_rooms", 526, "held-out test rooms"),
    ("--bank-runs", "bank_runs", 10, "runs of every library machine on each test room"),
    ("--rating-runs", "rating_runs", 1, "runs averaged into one rating"),
)
"""(flag, ``BuildParams`` field, its default, its description): written out so that ``--help``
imports no pydantic; a test holds them equal to the model's."""


def _db_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--db", metavar="URL", default=None,
        help="database URL (default: $FLEETREC_DATABASE_URL or sqlite:///fleetrec.db)",
    )  # fmt: skip


def _url(args: argparse.Namespace) -> str:
    from server.settings import Settings

    return str(args.db or Settings().database_url)


def _build(args: argparse.Namespace) -> int:
    from fleetrec.build.executor import make_executor
    from fleetrec.build.params import BuildParams
    from fleetrec.build.pipeline import run_build
    from server.db.engine import create_db_engine
    from server.db.migrate import upgrade

    values = {dest: getattr(args, dest) for _, dest, _, _ in BUILD_OPTIONS}
    params = BuildParams(
        seed=args.seed, rooms_dir=args.rooms, sim=sim_settings_from(args), **values
    )
    engine = create_db_engine(_url(args))
    upgrade(engine)
    executor = make_executor(args.workers, args.scheduler)
    t0 = time.perf_counter()
    try:
        report = run_build(engine, params, executor, progress=not args.quiet)
    finally:
        executor.close()
        engine.dispose()
    out = report.record() | {"wall_seconds": round(time.perf_counter() - t0, 3),
                             "executor": executor.name, "workers": executor.workers}  # fmt: skip
    if args.json:
        print(json.dumps(out))
    else:
        for ph in out["phases"]:
            unit = ph["unit"]
            print(
                f"{ph['phase']:<12} {ph['runs']:>9} {unit}s {ph['seconds']:>8.1f} s "
                f"{ph['runs_per_s']:>8.0f} {unit}s/s"
            )
        how = f"{executor.name}, {executor.workers} workers"
        print(f"build done in {out['wall_seconds']:.1f} s ({how})")
    return 0


def _upgrade(args: argparse.Namespace) -> int:
    from server.db.engine import create_db_engine
    from server.db.migrate import upgrade

    engine = create_db_engine(_url(args))
    rev = upgrade(engine)
    engine.dispose()
    print(f"schema at revision {rev}")
    return 0


def _status(args: argparse.Namespace) -> int:
    from fleetrec.build.status import db_status
    from server.db.engine import create_db_engine

    engine = create_db_engine(_url(args))
    out = db_status(engine)
    engine.dispose()
    if args.json:
        print(json.dumps(out))
    else:
        r = out["rooms"]
        schema = out["schema"]
        print(f"rooms: {r['train']} train, {r['test']} test, {r['fleet']} fleet")
        print(f"machines: {out['machines']} ({out['library']} in the library)")
        print(
            f"ratings: {out['ratings']}; bank runs: {out['bank_runs']}; complete: {out['complete']}"
        )
        print(f"schema: {schema['current']} (newest {schema['head']})")
    return 0


def _export(args: argparse.Namespace) -> int:
    from fleetrec.build.status import export_matrix
    from server.db.engine import create_db_engine

    engine = create_db_engine(_url(args))
    n_rooms, n_machines = export_matrix(engine, args.matrix, args.split)
    engine.dispose()
    print(f"wrote {args.matrix}: {n_rooms} rooms x {n_machines} machines")
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``build`` and the ``db`` group."""
    p = sub.add_parser(
        "build", help="build the policy library, the rating matrix and the test bank"
    )
    _db_arg(p)
    for flag, dest, default, description in BUILD_OPTIONS:
        p.add_argument(
            flag, dest=dest, type=int, default=default, help=f"{description} (default: {default})"
        )
    p.add_argument("--seed", type=int, default=0, help="build seed (default: 0)")
    p.add_argument(
        "--rooms", metavar="DIR", default=None, help="take the test rooms from the maps of DIR"
    )
    p.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all cores)"
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", default=None, help="run on this Dask scheduler"
    )
    p.add_argument("--json", action="store_true", help="print the phase report as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_sim_settings(p)
    p.set_defaults(run=_build)

    group = sub.add_parser("db", help="the rating database: schema, status, export")
    ds = group.add_subparsers(dest="db_command", required=True, metavar="ACTION")
    p = ds.add_parser("upgrade", help="bring the database to the newest schema")
    _db_arg(p)
    p.set_defaults(run=_upgrade)
    p = ds.add_parser("status", help="what the database holds")
    _db_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_status)
    p = ds.add_parser("export", help="write the rating matrix R as CSV")
    _db_arg(p)
    p.add_argument("--matrix", required=True, metavar="FILE.csv", help="CSV file to write")
    p.add_argument(
        "--split",
        default="train",
        choices=("train", "test", "fleet"),
        help="rooms (default: train)",
    )
    p.set_defaults(run=_export)
