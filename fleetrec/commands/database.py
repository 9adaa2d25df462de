"""``fleetrec build`` and ``fleetrec db upgrade|status|export|copy``."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from fleetrec.commands.config import (
    database_url,
    executor_of,
    open_database,
    sim_options,
    sim_settings_from,
)
from fleetrec.options import (
    Commands,
    command_group,
    existing_dir,
    new_file,
    non_negative_int,
    number,
    positive_int,
    shared,
)
from fleetrec.options import database_url as url_option
from formats import SPLITS

if TYPE_CHECKING:
    from server import Settings

BUILD_OPTIONS: tuple[tuple[str, str, int, str, Callable[[str], int]], ...] = (
    ("--train-rooms", "train_rooms", 1000, "training rooms (columns of R)", positive_int),
    ("--library-rooms", "library_rooms", 200, "training rooms that each give a machine",
     positive_int),
    ("--candidates", "candidates", 700, "random machines tried on each library room",
     positive_int),
    ("--test-rooms", "test_rooms", 526, "held-out test rooms", non_negative_int),
    ("--bank-runs", "bank_runs", 10, "runs of every library machine on each test room",
     non_negative_int),
    ("--rating-runs", "rating_runs", 1, "runs averaged into one rating", positive_int),
)  # fmt: skip
"""(flag, ``BuildParams`` field, its default, its description, its type: the field's lower bound):
written out so that ``--help`` imports no pydantic; a test holds them equal to the model's."""

HOMES_SHARE = ("--homes-share", "homes_share", 0.0,
               "share of the generated training and test rooms that are whole homes")  # fmt: skip
"""The mix option, a share in [0, 1] (``BuildParams.homes_share``; a test holds it equal)."""


def share(text: str) -> float:
    """A number from 0 to 1."""
    value = number(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be a share from 0 to 1, not {value:g}")
    return value


def _build(args: argparse.Namespace, settings: Settings) -> int:
    from fleetrec.build.params import BuildParams
    from fleetrec.build.pipeline import run_build

    values = {dest: getattr(args, dest) for _, dest, _, _, _ in BUILD_OPTIONS}
    values[HOMES_SHARE[1]] = getattr(args, HOMES_SHARE[1])
    params = BuildParams(
        seed=args.seed, rooms_dir=args.rooms, sim=sim_settings_from(args), **values
    )
    with (
        open_database(database_url(args, settings), upgrade=True, create=True) as engine,
        executor_of(args) as executor,
    ):
        t0 = time.perf_counter()
        report = run_build(engine, params, executor, progress=not args.quiet)
    out: dict[str, Any] = report.record() | {"params": params.model_dump(mode="json"),
                             "wall_seconds": round(time.perf_counter() - t0, 3),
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
        how = f"{executor.name}, {executor.workers} workers, homes share {params.homes_share:g}"
        print(f"build done in {out['wall_seconds']:.1f} s ({how})")
    return 0


def _upgrade(args: argparse.Namespace, settings: Settings) -> int:
    from server import draw_missing_diagrams
    from server.db import upgrade

    with open_database(database_url(args, settings), create=True) as engine:
        print(f"schema at revision {upgrade(engine)}")
        drawn = draw_missing_diagrams(engine, library_only=True)
        if drawn:
            print(f"drew {drawn} state diagrams of library machines (stored)")
    return 0


def _status(args: argparse.Namespace, settings: Settings) -> int:
    from fleetrec.build.status import db_status

    with open_database(database_url(args, settings)) as engine:
        out = db_status(engine)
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


def _export(args: argparse.Namespace, settings: Settings) -> int:
    from fleetrec.build.status import export_matrix

    with open_database(database_url(args, settings)) as engine:
        n_rooms, n_machines = export_matrix(engine, args.matrix, args.split)
    print(f"wrote {args.matrix}: {n_rooms} rooms x {n_machines} machines")
    return 0


def _copy(args: argparse.Namespace, settings: Settings) -> int:
    from server.db import copy_database

    with (
        open_database(database_url(args, settings)) as source,
        open_database(args.to, create=True) as target,
    ):
        copied = copy_database(
            source, target, None if args.quiet else lambda t, n: print(f"{t}: {n} rows")
        )
    print(f"copied {sum(copied.values())} rows in {len(copied)} tables")
    return 0


def register(sub: Commands) -> None:
    """Add ``build`` and the ``db`` group."""
    p = sub.add_parser(
        "build", help="build the policy library, the rating matrix and the test bank",
        parents=[*shared("db", "seed", "workers", "scheduler", "quiet"), sim_options()],
    )  # fmt: skip
    for flag, dest, default, description, kind in BUILD_OPTIONS:
        p.add_argument(flag, dest=dest, type=kind, default=default, help=description)
    p.add_argument(HOMES_SHARE[0], dest=HOMES_SHARE[1], type=share, default=HOMES_SHARE[2],
                   metavar="SHARE", help=f"{HOMES_SHARE[3]} (0 to 1)")  # fmt: skip
    p.add_argument("--rooms", metavar="DIR", type=existing_dir, default=None,
                   help="take the test rooms from the maps of DIR")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the phase report as one JSON object")
    p.set_defaults(run=_build, with_settings=True)

    ds = command_group(sub, "db", "the rating database: schema, status, export")
    p = ds.add_parser("upgrade", help="bring the database to the newest schema",
                      parents=shared("db"))  # fmt: skip
    p.set_defaults(run=_upgrade, with_settings=True)
    p = ds.add_parser("status", help="what the database holds", parents=shared("db", "json"))
    p.set_defaults(run=_status, with_settings=True)
    p = ds.add_parser("export", help="write the rating matrix R as CSV", parents=shared("db"))
    p.add_argument("--matrix", required=True, metavar="FILE.csv", type=new_file,
                   help="CSV file to write")  # fmt: skip
    p.add_argument("--split", default="train", choices=SPLITS, help="rooms")
    p.set_defaults(run=_export, with_settings=True)
    p = ds.add_parser(
        "copy", parents=shared("db", "quiet"),
        help="copy the whole database into a new, empty one (SQLite to PostgreSQL, or any pair)",
    )  # fmt: skip
    p.add_argument("--to", required=True, metavar="URL", type=url_option,
                   help="the empty database to copy into")  # fmt: skip
    p.set_defaults(run=_copy, with_settings=True)
