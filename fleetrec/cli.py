"""The ``fleetrec`` command line: one sub-command per job, errors as one clear line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pydantic import ValidationError
from sqlalchemy.exc import OperationalError

from fleetrec.build.store import BuildMismatchError
from fleetrec.commands import (
    bench,
    database,
    demo,
    experiment,
    fleet,
    machines,
    rooms,
    runs,
    service,
)
from fleetrec.experiment.data import ExperimentDataError
from robot_client.api import ApiError
from server.db.engine import DatabaseURLError
from server.recommend.config import ConfigError
from simulator.machine import MachineError
from simulator.room import RoomError

USER_ERRORS = (
    RoomError,
    MachineError,
    ValidationError,
    FileNotFoundError,
    IsADirectoryError,
    DatabaseURLError,
    BuildMismatchError,
    OperationalError,
    ExperimentDataError,
    ApiError,
    ConfigError,
)


def build_parser() -> argparse.ArgumentParser:
    """The whole command tree."""
    parser = argparse.ArgumentParser(
        prog="fleetrec",
        description="Pick a state machine for each robot vacuum of a fleet.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (demo, runs, rooms, machines, database, experiment, service, fleet, bench):
        module.register(sub)
    return parser


def _one_line(exc: Exception) -> str:
    if isinstance(exc, ValidationError):
        return "; ".join(
            f"{'.'.join(str(p) for p in e['loc'])}: {e['msg'].removeprefix('Value error, ')}"
            for e in exc.errors()
        )
    if isinstance(exc, OperationalError):
        return f"database: {str(exc.orig).strip().splitlines()[0] if exc.orig else exc}"
    return str(exc)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.run(args)
    except USER_ERRORS as exc:
        print(f"fleetrec {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
