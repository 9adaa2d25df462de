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

from sqlalchemy import Connection, bindparam, insert, select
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
