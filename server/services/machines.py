"""Machines: an operator uploads one (``POST /machines``), validated before it is stored; a robot
fetches one's document (``GET /machines/{id}``).

The document is validated by the format's one model (``formats.machine``, the one the simulator
runs): the schema's constraints, and what a schema cannot say (names are unique, states and
events that are referred to exist). A refusal names the field.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from sqlalchemy import Connection, bindparam, insert, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.ext.asyncio import AsyncConnection

from formats import MACHINE_FORMAT, MachineRead, machine_problems
from server.db import Machine
from server.errors import ConflictError, InvalidError


def create_machine(
    *, conn: Connection, name: str, doc: Any, picture: bytes | None = None
) -> MachineRead:
    """Validate and store an uploaded machine (not a library machine); 422 or 409 otherwise.

    ``picture``: a PNG of a run, drawn by the uploader (the server does not simulate).
    """
    problems = machine_problems(doc)
    if problems:
        raise InvalidError("machine: " + "; ".join(problems))
    text = json.dumps({"format": MACHINE_FORMAT, **doc}, separators=(",", ":"), allow_nan=False)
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


_MACHINE_DOC = select(Machine.doc, Machine.sha256).where(Machine.id == bindparam("machine_id"))
"""Built once: the robots' path runs it on every machine fetch."""


async def machine_document(*, conn: AsyncConnection, machine_id: int) -> tuple[str, str] | None:
    """The machine's stored document (JSON text) and its digest, or None."""
    row = (await conn.execute(_MACHINE_DOC, {"machine_id": machine_id})).first()
    return None if row is None else (str(row.doc), str(row.sha256))


def machines_without_diagram(
    *, conn: Connection, library_only: bool = False, ids: list[int] | None = None, limit: int = 1000
) -> list[tuple[int, str, str]]:
    """(id, name, document) of machines whose state diagram is not stored yet, in id order: the
    library's only, or of ``ids`` only, at most ``limit``."""
    q = select(Machine.id, Machine.name, Machine.doc).where(Machine.diagram.is_(None))
    if library_only:
        q = q.where(Machine.in_library.is_(True))
    if ids is not None:
        q = q.where(Machine.id.in_(ids))
    rows = conn.execute(q.order_by(Machine.id).limit(limit)).all()
    return [(int(i), str(n), str(d)) for i, n, d in rows]


def store_diagram(*, conn: Connection, machine_id: int, png: bytes) -> bool:
    """Store a machine's drawn state diagram, unless one is stored already; whether it was."""
    done = conn.execute(
        update(Machine)
        .where(Machine.id == machine_id, Machine.diagram.is_(None))
        .values(diagram=png)
    )
    return bool(done.rowcount)
