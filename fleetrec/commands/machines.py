"""``fleetrec machines random`` and ``fleetrec machines validate``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _random(args: argparse.Namespace) -> int:
    from simulator.randmachine import random_machines

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for i, m in enumerate(random_machines(args.count, args.seed, args.start), start=args.start):
        m.save(out / f"machine-{args.seed}-{i}.json")
    print(f"wrote {args.count} random machines of seed {args.seed} to {out}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from simulator.machine import Machine

    for path in args.files:
        m = Machine.load(path)
        print(f"{path}: ok ({len(m.states)} states, {len(m.timers)} timers)")
    return 0


def _schema(args: argparse.Namespace) -> int:
    from simulator.machine import json_schema

    print(json.dumps(json_schema(), indent=2))
    return 0


def _pictures(args: argparse.Namespace) -> int:
    from fleetrec.pictures import draw_pictures
    from server.db.engine import create_db_engine
    from server.db.migrate import upgrade
    from server.settings import Settings

    engine = create_db_engine(str(args.db or Settings().database_url))
    upgrade(engine)
    n = draw_pictures(engine, redraw=args.redraw)
    engine.dispose()
    print(f"drew {n} pictures")
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``machines`` group."""
    group = sub.add_parser("machines", help="random state machines, validation, JSON Schema")
    ms = group.add_subparsers(dest="machines_command", required=True, metavar="ACTION")
    p = ms.add_parser("random", help="write random machines INDEX.. of SEED as JSON files")
    p.add_argument("--count", type=int, required=True, help="number of machines")
    p.add_argument("--seed", type=int, default=0, help="generator seed (default: 0)")
    p.add_argument("--start", type=int, default=0, help="first machine index (default: 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write")
    p.set_defaults(run=_random)
    p = ms.add_parser("validate", help="check machine files against the format")
    p.add_argument("files", nargs="+", metavar="MACHINE.json")
    p.set_defaults(run=_validate)
    p = ms.add_parser("schema", help="print the JSON Schema of the machine format")
    p.set_defaults(run=_schema)
    p = ms.add_parser(
        "pictures", help="draw the console's runs of machines and of rooms' best machines"
    )
    p.add_argument(
        "--db", metavar="URL", default=None, help="database URL (default: $FLEETREC_DATABASE_URL)"
    )
    p.add_argument("--redraw", action="store_true", help="draw those that have one too")
    p.set_defaults(run=_pictures)
