"""``fleetrec machines random`` and ``fleetrec machines validate``."""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from typing import TYPE_CHECKING

from fleetrec.commands.config import add_series, database_url, open_database
from fleetrec.options import Commands, command_group, shared

if TYPE_CHECKING:
    from formats import Machine
    from server import Settings


def _random(args: argparse.Namespace) -> Iterator[tuple[str, Machine]]:
    from simulator import random_machines

    machines = random_machines(args.count, args.seed, args.start)
    return ((f"machine-{args.seed}-{i}.json", m) for i, m in enumerate(machines, args.start))


def _validate(args: argparse.Namespace) -> int:
    from formats import Machine

    for path in args.files:
        m = Machine.load(path)
        print(f"{path}: ok ({len(m.states)} states, {len(m.timers)} timers)")
    return 0


def _schema(args: argparse.Namespace) -> int:
    from formats import json_schema

    print(json.dumps(json_schema(), indent=2))
    return 0


def _pictures(args: argparse.Namespace, settings: Settings) -> int:
    from fleetrec.pictures import draw_pictures
    from server import draw_missing_diagrams

    with open_database(database_url(args, settings), upgrade=True) as engine:
        n = draw_pictures(engine, redraw=args.redraw)
        diagrams = draw_missing_diagrams(engine)
    print(f"drew {n} pictures, {diagrams} state diagrams")
    return 0


def register(sub: Commands) -> None:
    """Add the ``machines`` group."""
    ms = command_group(sub, "machines", "random state machines, validation, JSON Schema")
    add_series(ms, "random", "write random machines INDEX.. of SEED as JSON files",
               "random machines", _random)  # fmt: skip
    p = ms.add_parser("validate", help="check machine files against the format")
    p.add_argument("files", nargs="+", metavar="MACHINE.json")
    p.set_defaults(run=_validate)
    p = ms.add_parser("schema", help="print the JSON Schema of the machine format")
    p.set_defaults(run=_schema)
    p = ms.add_parser(
        "pictures", help="draw the console's runs of machines and of rooms' best machines, and the "
        "machines' missing state diagrams",
        parents=shared("db"),
    )  # fmt: skip
    p.add_argument("--redraw", action="store_true", help="draw those that have one too")
    p.set_defaults(run=_pictures, with_settings=True)
