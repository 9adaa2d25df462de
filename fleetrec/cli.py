"""The ``fleetrec`` command line: one sub-command per job, errors as one clear line."""

from __future__ import annotations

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
from fleetrec.commands.config import environment_settings, field_errors
from fleetrec.options import Parser, UsageError
from formats import UserError

USER_ERRORS: tuple[type[Exception], ...] = (
    UserError,
    FileNotFoundError,
    IsADirectoryError,
    NotADirectoryError,
    PermissionError,
)
"""Errors that are the user's (printed as one line) besides ``UsageError``: every package's own
derive from ``formats.UserError``; a file that cannot be opened is the user's too. Of the
libraries, a pydantic ``ValidationError`` (a bad setting) and SQLAlchemy's ``OperationalError``
(a database that does not answer) are (``_library_error``), looked at only if the command
imported them, so the command line does not import SQLAlchemy to start. Any other exception is a
bug: its traceback is shown."""

EPILOG = """\
Each option's default is shown in COMMAND --help. A value the command cannot take is refused
in one line on stderr, exit status 2. FLEETREC_DATABASE_URL and FLEETREC_RECOMMENDER__* set
what --db and the recommender options leave out."""


def _library_error(exc: Exception) -> str | None:
    """The one line of a library's error that is the user's, or None."""
    pydantic = sys.modules.get("pydantic")
    if pydantic is not None and isinstance(exc, pydantic.ValidationError):
        return field_errors(exc)
    sa = sys.modules.get("sqlalchemy.exc")
    if sa is not None and isinstance(exc, sa.OperationalError):
        return f"database: {str(exc.orig).strip().splitlines()[0] if exc.orig else exc}"
    return None


def build_parser() -> Parser:
    """The whole command tree."""
    parser = Parser(
        prog="fleetrec",
        description="Pick a state machine for each robot vacuum of a fleet.",
        epilog=EPILOG,
    )
    parser.set_defaults(with_settings=False)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (demo, runs, rooms, machines, database, experiment, service, fleet, bench):
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script: the command's status, 2 for the user's errors.

    The settings (``FLEETREC_*``) are built here, once, for the commands that take them.
    """
    command = "fleetrec"
    try:
        args = build_parser().parse_args(argv)
        command = args.prog
        code: int = args.run(args, environment_settings()) if args.with_settings else args.run(args)
    except UsageError as exc:
        return _refuse(exc.prog or command, str(exc))
    except USER_ERRORS as exc:
        return _refuse(command, str(exc))
    except Exception as exc:
        line = _library_error(exc)
        if line is None:
            raise
        return _refuse(command, line)
    return code


def _refuse(command: str, message: str) -> int:
    lines = (line.strip() for line in message.splitlines())
    print(f"{command}: error: {' '.join(line for line in lines if line)}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
