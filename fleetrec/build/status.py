"""What a database holds: ``fleetrec db status`` and ``fleetrec db export``."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Engine, func, inspect, select

from fleetrec.build import store
from formats import SPLITS
from server import load_training
from server.db import Build, BuildBatch, Room, current_revision, head_revision


def db_status(engine: Engine) -> dict[str, Any]:
    """Counts, schema revision, the stored build and whether it is complete."""
    revision = current_revision(engine)
    out: dict[str, Any] = {"schema": {"current": revision, "head": head_revision()}}
    if revision is None or not inspect(engine).has_table("builds"):
        out.update(rooms=dict.fromkeys(SPLITS, 0), machines=0, library=0, ratings=0, bank_runs=0,
                   complete=False, build=None, phases={})  # fmt: skip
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


def export_matrix(engine: Engine, path: str | Path, split: str = "train") -> tuple[int, int]:
    """Write R as CSV: one row per room (id, name), one column per machine id; empty if missing."""
    with engine.connect() as conn:
        matrix = load_training(conn, split)
        names = dict(conn.execute(select(Room.id, Room.name).where(Room.split == split)).all())
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["room_id", "room_name", *(f"machine_{m}" for m in matrix.machine_ids)])
        for room_id, row in zip(matrix.room_ids, matrix.R, strict=True):
            w.writerow(
                [room_id, names[room_id], *("" if np.isnan(v) else repr(float(v)) for v in row)]
            )
    return len(matrix.room_ids), len(matrix.machine_ids)
