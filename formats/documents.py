"""The one loader of our documents: a file's bytes (a machine's JSON, a room's ``.room``), or a
refusal in one line naming the file and the reason; and the one JSON parser of every document
that comes from outside (request bodies, uploads, files): standard JSON only, bounded."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def _refuse_constant(name: str) -> Any:
    raise json.JSONDecodeError(f"{name} is not JSON", name, 0)


def parse_json(data: bytes | str) -> Any:
    """Standard JSON (RFC 8259) only, or a ``json.JSONDecodeError``: ``NaN`` and ``Infinity``
    (which Python's ``json`` reads) are refused, bytes must be UTF-8, and nesting deeper than the
    parser's recursion limit (about 1,000 levels) is refused rather than raised as a
    ``RecursionError``. A document's size is bounded by whoever read it (the body and form
    limits)."""
    try:
        return json.loads(data, parse_constant=_refuse_constant)
    except UnicodeDecodeError as exc:
        raise json.JSONDecodeError("not UTF-8", "", exc.start) from None
    except RecursionError:
        raise json.JSONDecodeError("nested too deep", "", 0) from None


def json_problem(exc: json.JSONDecodeError) -> str:
    """A parse error in words, for a message: ``what at line L, column C``."""
    return f"{exc.msg} at line {exc.lineno}, column {exc.colno}"


def read_document(path: str | Path, kind: str, error: type[ValueError]) -> tuple[bytes, str]:
    """The bytes of the ``kind`` file at ``path`` and its name for messages; ``error`` if it
    cannot be read."""
    p = Path(path)
    try:
        return p.read_bytes(), str(p)
    except OSError as exc:
        raise error(f"{p}: cannot read {kind} file ({exc.strerror})") from None
