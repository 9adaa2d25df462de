"""The command line's parser: one-line errors, defaults shown by the formatter, checked values.

Every option that several commands take is declared once here (``shared("db", "seed", ...)``
gives the parent parsers, argparse's ``parents=``); every value is checked by its ``type`` as it
is parsed, so that a bad one is refused before any work, in one line naming the option. This
module imports nothing but the standard library: building the parser, and ``--help``, stay fast.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn, TypeAlias
from urllib.parse import urlsplit


class UsageError(Exception):
    """What the user asked cannot be done: printed as one line, exit status 2.

    Raised by the parser (``prog`` names the command) and by commands for a bad combination of
    values; ``cli.main`` prints ``PROG: error: MESSAGE``.
    """

    def __init__(self, message: str, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


class Unset:
    """The default of an option whose absence means something: shown as ``meaning`` in ``--help``.

    The parser turns it into ``None`` once parsed, so that a command sees ``None`` for "not given".
    """

    def __init__(self, meaning: str) -> None:
        self.meaning = meaning

    def __str__(self) -> str:
        return self.meaning

    def __repr__(self) -> str:
        return f"Unset({self.meaning!r})"


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """The help of ``fleetrec``: each option's default after its help.

    None is shown for flags, required options and options whose absence means nothing; the
    descriptions keep their line breaks.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False or action.required:
            return action.help
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line and whose ``Unset`` defaults are ``None``.

    An error raises ``UsageError`` (``cli.main`` prints it) instead of printing the usage and
    exiting; sub-command parsers are of this class too; ``args.prog`` is the command that was
    parsed (``fleetrec db status``).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self.set_defaults(prog=self.prog)  # the command that runs: ``fleetrec db status``

    def error(self, message: str) -> NoReturn:
        """Raise the one line instead of printing the usage and exiting."""
        raise UsageError(message, prog=self.prog)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        """Parse, then every ``Unset`` default becomes ``None``."""
        ns, rest = super().parse_known_args(args, namespace)
        for name, value in vars(ns).items():
            if isinstance(value, Unset):
                setattr(ns, name, None)
        return ns, rest


Commands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"
"""The sub-commands of a parser (``add_parser`` adds one)."""


def command_group(sub: Commands, name: str, help: str, metavar: str = "ACTION") -> Commands:
    """Add the command ``name`` whose own sub-commands (``fleetrec NAME ACTION``) are returned."""
    group = sub.add_parser(name, help=help)
    actions: Commands = group.add_subparsers(dest=f"{name}_command", required=True, metavar=metavar)
    return actions


# Value types: each checks the text and says what it wants (argparse adds the option's name).


def _number(kind: Callable[[str], Any], text: str, what: str) -> Any:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
    return value


def number(text: str) -> float:
    """A finite number."""
    value: float = _number(float, text, "a number")
    return value


def positive_int(text: str) -> int:
    """A whole number of at least 1 (a count)."""
    value: int = _number(int, text, "a whole number")
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def non_negative_int(text: str) -> int:
    """A whole number of at least 0 (a seed, an index, an optional count)."""
    value: int = _number(int, text, "a whole number")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0, not {value}")
    return value


def port(text: str) -> int:
    """A TCP port, 1 to 65535."""
    value: int = _number(int, text, "a port number")
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port from 1 to 65535, not {value}")
    return value


def positive_float(text: str) -> float:
    """A finite number above 0 (a duration, a size)."""
    value = number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be more than 0, not {value:g}")
    return value


def non_negative_float(text: str) -> float:
    """A finite number of at least 0 (a pause that may be none)."""
    value = number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0, not {value:g}")
    return value


def float_list(text: str) -> tuple[float, ...]:
    """Numbers separated by commas, at least one."""
    values = tuple(number(v.strip()) for v in text.split(",") if v.strip())
    if not values:
        raise argparse.ArgumentTypeError("needs at least one number")
    return values


def positive_int_list(text: str) -> tuple[int, ...]:
    """Whole numbers of at least 1 separated by commas, at least one."""
    values = tuple(positive_int(v.strip()) for v in text.split(",") if v.strip())
    if not values:
        raise argparse.ArgumentTypeError("needs at least one number")
    return values


def names_list(*known: str) -> Callable[[str], tuple[str, ...]]:
    """A type: names of ``known`` separated by commas, at least one."""

    def names(text: str) -> tuple[str, ...]:
        values = tuple(v.strip() for v in text.split(",") if v.strip())
        bad = [v for v in values if v not in known]
        if bad or not values:
            wanted = f"names among {', '.join(known)}"
            raise argparse.ArgumentTypeError(f"{text!r} is not {wanted} separated by commas")
        return values

    return names


def http_url(text: str) -> str:
    """An http:// or https:// address with a host."""
    parts = urlsplit(text)
    if parts.scheme not in ("http", "https") or not parts.netloc:
        raise argparse.ArgumentTypeError(f"{text!r} is not an http:// or https:// URL")
    return text


_DATABASE_URL = re.compile(r"(sqlite|postgresql|postgres)(\+\w+)?://")


def database_url(text: str) -> str:
    """A database URL of a kind fleetrec runs on (the rest is checked when it is opened)."""
    if not _DATABASE_URL.match(text):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a database URL (sqlite:///FILE or postgresql://USER@HOST/DB)"
        )
    return text


def existing_dir(text: str) -> str:
    """A folder that exists."""
    if not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such folder")
    return text


def existing_file(text: str) -> str:
    """A file that exists."""
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    return text


def new_file(text: str) -> str:
    """A file to write: its folder exists and it is no folder itself."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder")
    if not path.resolve().parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such folder {str(path.parent)!r}")
    return text


PICTURE_SUFFIXES = (".png", ".svg", ".pdf", ".jpg", ".jpeg", ".webp")
"""The kinds of picture a command writes (matplotlib's usual formats), told by the suffix."""


def new_picture(text: str) -> str:
    """A picture to write (``new_file``) whose suffix says a kind of ``PICTURE_SUFFIXES``."""
    if Path(text).suffix.lower() not in PICTURE_SUFFIXES:
        kinds = ", ".join(PICTURE_SUFFIXES)
        raise argparse.ArgumentTypeError(f"{text}: not a picture file name (one of {kinds})")
    return new_file(text)


def out_dir(text: str) -> str:
    """A folder to write into: it exists, or it is made (so no file may stand there)."""
    if Path(text).exists() and not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, not a folder")
    return text


_ADDRESS = re.compile(r"([a-z][a-z0-9+]*://)?\S+:\d+")


def scheduler_address(text: str) -> str:
    """A Dask scheduler's address: ``[tcp://]HOST:PORT``."""
    if not _ADDRESS.fullmatch(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a scheduler address (tcp://HOST:PORT)")
    return text


# Options several commands take, each declared once.

DATABASE_DEFAULT = Unset("$FLEETREC_DATABASE_URL, else sqlite:///fleetrec.db")
"""What ``--db`` is when not given (``server.settings``' default; a test keeps them equal)."""


def _db(p: Parser) -> None:
    p.add_argument("--db", metavar="URL", type=database_url, default=DATABASE_DEFAULT,
                   help="database URL")  # fmt: skip


def _json(p: Parser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _quiet(p: Parser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _workers(p: Parser) -> None:
    p.add_argument("--workers", type=positive_int, metavar="N", default=Unset("all cores"),
                   help="simulation processes on this machine")  # fmt: skip


def _scheduler(p: Parser) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS", type=scheduler_address, default=None,
                   help="run on this Dask scheduler (tcp://HOST:8786), not --workers")  # fmt: skip


def _seed(p: Parser) -> None:
    p.add_argument("--seed", type=non_negative_int, default=0,
                   help="seed of all drawn at random: the same seed, the same result")  # fmt: skip


def _series(p: Parser) -> None:
    p.add_argument("--count", type=positive_int, required=True, help="how many to write")
    p.add_argument("--start", type=non_negative_int, default=0, help="index of the first")
    p.add_argument("--out", required=True, metavar="DIR", type=out_dir,
                   help="folder to write (made if missing)")  # fmt: skip


_SHARED: dict[str, Callable[[Parser], None]] = {
    "db": _db, "json": _json, "quiet": _quiet, "workers": _workers, "scheduler": _scheduler,
    "seed": _seed, "series": _series,
}  # fmt: skip


def shared(*names: str) -> list[argparse.ArgumentParser]:
    """Parent parsers (``parents=``) of the shared options ``names`` ("db", "json", ...)."""
    parents: list[argparse.ArgumentParser] = []
    for name in names:
        parent = Parser(add_help=False)
        _SHARED[name](parent)
        parents.append(parent)
    return parents
