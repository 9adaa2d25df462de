"""The ``fleetrec`` command line: one sub-command per job, errors as one clear line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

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

USER_ERRORS = (
    ("simulator.room", "RoomError"),
    ("simulator.machine", "MachineError"),
    ("pydantic", "ValidationError"),
    ("builtins", "FileNotFoundError"),
    ("builtins", "IsADirectoryError"),
    ("server.db.engine", "DatabaseURLError"),
    ("fleetrec.build.store", "BuildMismatchError"),
    ("sqlalchemy.exc", "OperationalError"),
    ("fleetrec.experiment.data", "ExperimentDataError"),
    ("robot_client.api", "ApiError"),
    ("server.recommend.config", "ConfigError"),
)
"""Errors that are the user's (printed as one line): (module, class). Only the modules a command
has imported are looked at (an error of a module never imported cannot have been raised), so the
command line does not import SQLAlchemy or the simulator to start."""


def user_errors() -> tuple[type[Exception], ...]:
    """The classes of ``USER_ERRORS`` whose modules are loaded."""
    return tuple(getattr(sys.modules[mod], name) for mod, name in USER_ERRORS if mod in sys.modules)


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
    from pydantic import ValidationError

    if isinstance(exc, ValidationError):
        return "; ".join(
            f"{'.'.join(str(p) for p in e['loc'])}: {e['msg'].removeprefix('Value error, ')}"
            for e in exc.errors()
        )
    exc_mod = sys.modules.get("sqlalchemy.exc")
    if exc_mod is not None and isinstance(exc, exc_mod.OperationalError):
        return f"database: {str(exc.orig).strip().splitlines()[0] if exc.orig else exc}"
    return str(exc)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.run(args)
    except Exception as exc:
        if not isinstance(exc, user_errors()):
            raise
        print(f"fleetrec {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
