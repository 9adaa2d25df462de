"""What a database holds: ``fleetrec db status`` and ``fleetrec db export``."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Engine, func, inspect, select

from fleetrec.build import store
from server.db.migrate import current_revision, head_revision
from server.db.models import Build, BuildBatch, Machine, Rating, Room


def db_status(engine: Engine) -> dict[str, Any]:
    """Counts, schema revision, the stored build and whether it is complete."""
    revision = current_revision(engine)
    out: dict[str, Any] = {"schema": {"current": revision, "head": head_revision()}}
    if revision is None or not inspect(engine).has_table("builds"):
        out.update(rooms={"train": 0, "test": 0, "fleet": 0}, machines=0, library=0, ratings=0,
                   bank_runs=0, complete=False, build=None, phases={})  # fmt: skip
        return out
    with engine.connect() as conn:
        out.update(store.counts(conn))
        params = store.stored_params(conn)
        completed = conn.execute(
            select(Build.completed_at).where(Build.id == store.BUILD_ID)
        ).scalar()
        phases = conn.execute(
            select(BuildBatch.phase, func.count(), func.sum(BuildBatch.runs)).group_by(
                BuildBatch.phase
            )
        ).all()
    out["complete"] = completed is not None
    out["build"] = None if params is None else params.model_dump(mode="json")
    out["phases"] = {p: {"batches": int(n), "runs": int(r or 0)} for p, n, r in phases}
    return out


def rating_matrix(
    engine: Engine, split: str = "train"
) -> tuple[list[tuple[int, str]], list[tuple[int, str]], np.ndarray]:
    """R as (rooms, machines, array rooms x machines) with NaN where a cell is missing."""
    with engine.connect() as conn:
        rooms = [
            (int(i), str(n))
            for i, n in conn.execute(
                select(Room.id, Room.name).where(Room.split == split).order_by(Room.id)
            )
        ]
        machines = [
            (int(i), str(n))
            for i, n in conn.execute(
                select(Machine.id, Machine.name)
                .where(Machine.in_library.is_(True))
                .order_by(Machine.id)
            )
        ]
        r_index = {r: a for a, (r, _) in enumerate(rooms)}
        m_index = {m: b for b, (m, _) in enumerate(machines)}
        matrix = np.full((len(rooms), len(machines)), np.nan)
        q = (
            select(Rating.room_id, Rating.machine_id, Rating.coverage)
            .join(Room, Room.id == Rating.room_id)
            .where(Room.split == split)
        )
        for room_id, machine_id, cov in conn.execute(q):
            if machine_id in m_index:
                matrix[r_index[room_id], m_index[machine_id]] = cov
    return rooms, machines, matrix


def export_matrix(engine: Engine, path: str | Path, split: str = "train") -> tuple[int, int]:
    """Write R as CSV: one row per room (id, name), one column per machine id; empty if missing."""
    rooms, machines, matrix = rating_matrix(engine, split)
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["room_id", "room_name", *(f"machine_{m}" for m, _ in machines)])
        for (room_id, name), row in zip(rooms, matrix, strict=True):
            w.writerow([room_id, name, *("" if np.isnan(v) else repr(float(v)) for v in row)])
    return len(rooms), len(machines)
