"""What a build reads from and writes to SQL: one transaction per batch, with its ledger row."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, Engine, Table, func, insert, select, update

from fleetrec.build.params import BuildParams
from formats import SPLITS, UserError
from server.db import (
    BankRun,
    Build,
    BuildBatch,
    Machine,
    Rating,
    Room,
    RunSettings,
    sync_sequences,
)

BUILD_ID = 1
SETTINGS_ID = 1


class BuildMismatchError(UserError):
    """The database holds a build with other parameters."""


def _table(model: type[Any]) -> Table:
    table: Table = model.__table__
    return table


def stored_params(conn: Connection) -> BuildParams | None:
    """The parameters of the stored build, if any."""
    row = conn.execute(select(Build.params).where(Build.id == BUILD_ID)).scalar_one_or_none()
    return None if row is None else BuildParams.model_validate_json(row)


def ensure_build(engine: Engine, params: BuildParams) -> bool:
    """Record the build, or check that the stored one has the same parameters.

    Returns True when a build with these parameters was already stored (a resumption).
    """
    with engine.begin() as conn:
        old = stored_params(conn)
        if old is not None:
            if old.digest() != params.digest():
                diff = ", ".join(
                    f"{k}: stored {a!r}, asked {b!r}"
                    for k, (a, b) in old.differences(params).items()
                )
                raise BuildMismatchError(
                    "the database holds a build with other parameters; use the same arguments "
                    f"to resume it, or another database ({diff})"
                )
            return True
        conn.execute(
            insert(_table(Build)),
            {"id": BUILD_ID, "params": params.canonical(), "params_hash": params.digest()},
        )
        doc = json.dumps(params.sim.record(), sort_keys=True, separators=(",", ":"))
        conn.execute(
            insert(_table(RunSettings)),
            {"id": SETTINGS_ID, "hash": hashlib.sha256(doc.encode()).hexdigest(), "doc": doc},
        )
        return False


def done_batches(engine: Engine, phase: str) -> set[int]:
    """Batches of ``phase`` already committed."""
    with engine.connect() as conn:
        rows = conn.execute(select(BuildBatch.batch).where(BuildBatch.phase == phase))
        return {int(r) for r in rows.scalars()}


def commit_batch(
    engine: Engine,
    phase: str,
    batch: int,
    rows: Mapping[type[Any], Sequence[Mapping[str, Any]]],
    runs: int,
    seconds: float,
) -> None:
    """Insert a batch's rows and its ledger row in one transaction: all of it or none."""
    with engine.begin() as conn:
        for model, values in rows.items():
            if values:
                conn.execute(insert(_table(model)), list(values))
        conn.execute(
            insert(_table(BuildBatch)),
            {"phase": phase, "batch": batch, "runs": runs, "seconds": seconds},
        )


def mark_complete(engine: Engine) -> None:
    """Stamp the build as complete, and let sequences follow the explicit ids of a build."""
    with engine.begin() as conn:
        conn.execute(
            update(_table(Build))
            .where(Build.id == BUILD_ID, Build.completed_at.is_(None))
            .values(completed_at=func.now())
        )
        sync_sequences(conn)


def rooms_of(
    engine: Engine, split: str, ids: Iterable[int] | None = None
) -> list[tuple[int, bytes]]:
    """(id, room bytes) of a split's rooms in id order, or of the given ids."""
    q = select(Room.id, Room.grid).where(Room.split == split).order_by(Room.id)
    if ids is not None:
        q = q.where(Room.id.in_(list(ids)))
    with engine.connect() as conn:
        return [(int(i), bytes(g)) for i, g in conn.execute(q) if g is not None]


def library_of(engine: Engine) -> list[tuple[int, str]]:
    """(id, JSON) of the library machines, in id order."""
    q = select(Machine.id, Machine.doc).where(Machine.in_library.is_(True)).order_by(Machine.id)
    with engine.connect() as conn:
        return [(int(i), str(d)) for i, d in conn.execute(q)]


def counts(conn: Connection) -> dict[str, Any]:
    """Row counts of the build's tables."""
    by_split = dict(conn.execute(select(Room.split, func.count()).group_by(Room.split)).all())
    return {
        "rooms": {s: int(by_split.get(s, 0)) for s in SPLITS},
        "machines": int(conn.execute(select(func.count()).select_from(Machine)).scalar_one()),
        "library": int(
            conn.execute(select(func.count()).where(Machine.in_library.is_(True))).scalar_one()
        ),
        "ratings": int(conn.execute(select(func.count()).select_from(Rating)).scalar_one()),
        "bank_runs": int(conn.execute(select(func.count()).select_from(BankRun)).scalar_one()),
    }


def insert_synthetic(conn: Connection, R: npt.NDArray[np.float64], docs: Sequence[str]) -> None:
    """A library (``docs``) rated by ``R`` on as many bare training rooms: a world without a build.

    Room i is ``train-{i:04d}`` (id i + 1, no grid) and machine j ``lib-{j:03d}`` (id j + 1), as a
    build numbers them; the benchmarks and the tests seed their databases with it.
    """
    rooms, machines = R.shape
    conn.execute(insert(_table(Room)), [
        {"id": i + 1, "name": f"train-{i:04d}", "split": "train", "origin": "generated",
         "rows": 0, "cols": 0, "cell_m": 0.0254, "meta": "{}"} for i in range(rooms)
    ])  # fmt: skip
    conn.execute(insert(_table(Machine)), [
        {"id": j + 1, "name": f"lib-{j:03d}", "doc": d, "in_library": True,
         "sha256": hashlib.sha256(d.encode()).hexdigest()} for j, d in enumerate(docs)
    ])  # fmt: skip
    conn.execute(insert(_table(Rating)), [
        {"room_id": i + 1, "machine_id": j + 1, "coverage": float(R[i, j]), "runs": 1, "seed": 0}
        for i in range(rooms) for j in range(machines)
    ])  # fmt: skip
    sync_sequences(conn)
