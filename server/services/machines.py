"""``POST /machines``: an operator uploads a state machine, validated before it is stored.

The server does not import the simulator; it validates a document against the format's JSON
Schema (``server/machine.schema.json``, a copy of the one the simulator ships, which a test keeps
identical) and then checks what a schema cannot say: names are unique, states and events that are
referred to exist. A test feeds the same documents to both validators and expects the same verdict.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from functools import cache
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError
from sqlalchemy import Connection, insert, select
from sqlalchemy.exc import IntegrityError

from server.db.models import Machine
from server.errors import ConflictError, InvalidError
from server.schemas import MachineRead

SCHEMA_PATH = Path(__file__).parent.parent / "machine.schema.json"
BUMP_RE = re.compile(r"^bump(0|[1-9][0-9]*)$")


@cache
def _validator() -> Draft202012Validator:
    return Draft202012Validator(json.loads(SCHEMA_PATH.read_text()))


def _where(error: ValidationError) -> str:
    out = ""
    for part in error.absolute_path:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out


def _not_finite(value: Any, where: str = "") -> str | None:
    """The first number that is NaN or infinite (a JSON Schema "number" lets NaN through)."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"{where or 'machine'}: {value} is not a finite number"
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(
        value, list) else ()  # fmt: skip
    for k, v in items:
        found = _not_finite(
            v, f"{where}[{k}]" if isinstance(k, int) else f"{where}.{k}".lstrip(".")
        )
        if found:
            return found
    return None


def machine_problems(doc: Any) -> list[str]:
    """What is wrong with a machine document, each naming its field; empty if it is valid."""
    bad = _not_finite(doc)
    if bad is not None:
        return [bad]
    errors = sorted(_validator().iter_errors(doc), key=lambda e: list(map(str, e.absolute_path)))
    if errors:
        return [f"{_where(e)}: {e.message}" if _where(e) else e.message for e in errors[:5]]
    return _reference_problems(doc)


def _reference_problems(doc: dict[str, Any]) -> list[str]:
    names = [s["name"] for s in doc["states"]]
    for i, n in enumerate(names):
        if names.index(n) != i:
            return [f"states[{i}].name: duplicate state name {n!r}"]
    if doc["initial"] not in names:
        return [f"initial: unknown state {doc['initial']!r}"]
    timers = [t["name"] for t in doc.get("timers", [])]
    for i, t in enumerate(timers):
        if timers.index(t) != i:
            return [f"timers[{i}].name: duplicate timer name {t!r}"]
        if t == "collision" or BUMP_RE.match(t):
            return [f"timers[{i}].name: {t!r} is a sensor event name"]
    for i, tr in enumerate(doc.get("transitions", [])):
        if tr["from"] not in names:
            return [f"transitions[{i}].from: unknown state {tr['from']!r}"]
        if tr["on"] != "collision" and not BUMP_RE.match(tr["on"]) and tr["on"] not in timers:
            return [f"transitions[{i}].on: unknown event {tr['on']!r} "
                    "(collision, bump<N> or a timer of this machine)"]  # fmt: skip
        for j, target in enumerate(tr["to"]):
            if target not in names:
                return [f"transitions[{i}].to[{j}]: unknown state {target!r}"]
    return []


def create_machine(
    *, conn: Connection, name: str, doc: Any, picture: bytes | None = None
) -> MachineRead:
    """Validate and store an uploaded machine (not a library machine); 422 or 409 otherwise.

    ``picture``: a PNG of a run, drawn by the uploader (the server does not simulate).
    """
    problems = machine_problems(doc)
    if problems:
        raise InvalidError("machine: " + "; ".join(problems))
    text = json.dumps(
        {"format": "fleetrec.machine/1", **doc}, separators=(",", ":"), allow_nan=False
    )
    sha = hashlib.sha256(text.encode()).hexdigest()
    try:
        with conn.begin_nested():
            machine_id = conn.execute(
                insert(Machine)
                .values(name=name, doc=text, sha256=sha, in_library=False, picture=picture)
                .returning(Machine.id)
            ).scalar_one()
    except IntegrityError:
        if conn.execute(select(Machine.id).where(Machine.name == name)).first() is None:
            raise
        raise ConflictError(f"a machine is already called {name!r}") from None
    return MachineRead(machine_id=int(machine_id), name=name, in_library=False, sha256=sha)
