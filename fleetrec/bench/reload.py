"""``fleetrec bench reload``: the time to read R's fleet part, before and after the aggregates.

A synthetic SQLite database: a training R, ``fleet_rooms`` fleet rooms and ``trials`` trials
spread over them (each room measures a random subset of the library, as a bandit would, more
often the machines it likes). *Before* is what a reload cost when R's fleet part was summed from
the trials (an AVG over every trial ever reported, grouped by room and machine); *after* is
``server.library.fleet_means``, which reads ``room_machine_stats``, kept at report time. Both
are measured in the same run on the same database, median of ``repeats``.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import func, insert, select

from fleetrec.bench.server import seed_synthetic
from formats import stream
from server import fleet_means, load_training
from server.db import Room, Trial, create_db_engine, upgrade

LEGACY_MEANS = (
    select(Trial.room_id, Trial.machine_id, func.avg(Trial.coverage))
    .join(Room, Room.id == Trial.room_id)
    .where(Room.split == "fleet")
    .group_by(Trial.room_id, Trial.machine_id)
)
"""How the fleet's means were read before ``room_machine_stats``: from every trial."""


def _seed_fleet(engine: Any, rooms: int, trials: int, machines: int, seed: int) -> int:
    rng = stream(seed)
    first = 1_000_000
    with engine.begin() as conn:
        conn.execute(insert(Room), [
            {"id": first + i, "name": f"fleet-{i:05d}", "split": "fleet", "origin": "fleet",
             "rows": 0, "cols": 0, "cell_m": 0.0254, "meta": "{}"} for i in range(rooms)
        ])  # fmt: skip
    per_room = trials // rooms
    chunk = 200_000
    batch: list[dict[str, Any]] = []
    with engine.begin() as conn:
        for i in range(rooms):
            tried = rng.choice(machines, size=int(rng.integers(5, 60)), replace=False)
            picks = tried[np.minimum(rng.geometric(0.15, per_room) - 1, tried.size - 1)]
            cov = rng.random(per_room)
            batch.extend(
                {"room_id": first + i, "machine_id": int(m) + 1, "coverage": float(c)}
                for m, c in zip(picks, cov, strict=True)
            )
            if len(batch) >= chunk:
                conn.execute(insert(Trial), batch)
                batch = []
        if batch:
            conn.execute(insert(Trial), batch)
    return per_room * rooms


def bench_reload(
    *, fleet_rooms: int = 10_000, trials: int = 1_000_000, train_rooms: int = 1000,
    machines: int = 200, repeats: int = 5, seed: int = 0,
) -> dict[str, Any]:  # fmt: skip
    """Seed the database, then time both ways of reading the fleet's means."""
    with tempfile.TemporaryDirectory() as tmp:
        engine = create_db_engine(f"sqlite:///{Path(tmp) / 'reload.db'}")
        upgrade(engine)
        seed_synthetic(engine, rooms=train_rooms, machines=machines, seed=seed)
        t0 = time.perf_counter()
        stored = _seed_fleet(engine, fleet_rooms, trials, machines, seed)
        seed_s = time.perf_counter() - t0
        with engine.connect() as conn:
            column = load_training(conn).column
            before, after = [], []
            for _ in range(repeats):
                t = time.perf_counter()
                legacy = conn.execute(LEGACY_MEANS).all()
                before.append(time.perf_counter() - t)
                t = time.perf_counter()
                means = fleet_means(conn, column)
                after.append(time.perf_counter() - t)
        cells = sum(int(np.isfinite(m).sum()) for m in means.values())
        same = cells == len(legacy) and all(
            abs(means[int(r)][column[int(m)]] - float(v)) < 1e-9 for r, m, v in legacy
        )
        engine.dispose()
    return {
        "fleet_rooms": fleet_rooms, "trials": stored, "train_rooms": train_rooms,
        "machines": machines, "cells": cells, "repeats": repeats, "seed_s": round(seed_s, 1),
        "before_s": round(statistics.median(before), 4),
        "after_s": round(statistics.median(after), 4),
        "speedup": round(statistics.median(before) / statistics.median(after), 1),
        "same_means": same,
        "engine": "sqlite",
    }  # fmt: skip
