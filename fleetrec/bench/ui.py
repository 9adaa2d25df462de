"""The console's benchmark: every page's server time on a database of the paper's size.

A synthetic database: 1,000 training rooms rated on 200 library machines (each with its stored
picture and state diagram, as a build stores them), 139,800 other machines (an older build's
candidates: no picture, no diagram), 526 test rooms with a bank of runs, 1,000 fleet rooms on the
test rooms' maps and 300,000 decided and reported trials among them (spread over the last day).
Each page is requested in-process (ASGI, no network) after one warm-up; the figures are the
median and the 95th percentile of the time from request to response, and the statements each
ran. ``fleetrec/bench/ui_browser.py`` loads the pages in Chromium on a served copy.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import io
import json
import statistics
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Connection, Engine, event, insert, select, update

from fleetrec.bench.crawl import login
from fleetrec.bench.server import seed_synthetic
from formats import stream
from server.db import (
    BankRun,
    Decision,
    Machine,
    Room,
    RoomPicture,
    Trial,
    create_db_engine,
    sync_sequences,
    upgrade,
)
from server.services import create_token

TRANSACTION_CONTROL = ("BEGIN", "BEGIN IMMEDIATE", "COMMIT", "ROLLBACK")
"""Statements not counted (SQLite's BEGIN is sent explicitly)."""
PAGES = (
    "/ui/",
    "/ui/overview/panel",
    "/ui/rooms",
    "/ui/rooms?sort=trials&desc=1",
    "/ui/rooms?split=fleet&sort=last_trial&desc=1",
    "/ui/rooms.csv?split=fleet",
    "/ui/rooms/{room}",
    "/ui/rooms/{room}/coverage.png",
    "/ui/rooms/{room}/map.png",
    "/ui/machines",
    "/ui/machines?show=other&page=5000",
    "/ui/machines/1",
    "/ui/machines/1/diagram.png",
    "/ui/machines/1/picture.png",
    "/ui/matrix",
    "/ui/matrix.png",
    "/ui/matrix/cell?room=1&machine=1",
    "/ui/strategies",
    "/ui/strategies/fleet.png",
    "/ui/activity",
    "/ui/tokens",
    "/ui/audit",
    "/rooms?limit=40",
)
"""The pages timed; charts are timed from their cache (the first, drawing, request apart)."""


TRAIN, TEST, FLEET, MACHINES = 1000, 526, 1000, 200
"""The paper's database: its training, test and fleet rooms, and its library machines."""
IN_ALL = 140_000
"""Machines stored in all, as an older build stored every candidate (the library among them)."""
BANK_REPS = 10
"""Runs of each library machine on each test room."""
TEST_SEED = 7
"""The seed of the test rooms' generated maps (``generated:7:INDEX``, their fleet rooms' ref)."""


def _rooms(first_id: int, n: int, split: str, origin: str) -> list[dict[str, Any]]:
    """``n`` rooms of ``split`` without a map (``<split>-0000``, ...), their ids from
    ``first_id``: the test rooms generated (seed ``TEST_SEED``), each fleet room on test room
    ``i % TEST``'s map."""

    def meta(i: int) -> str:
        if split == "test":
            return json.dumps({"seed": TEST_SEED, "index": i})
        return (
            json.dumps({"ref": f"generated:{TEST_SEED}:{i % TEST}"}) if split == "fleet" else "{}"
        )

    return [
        {
            "id": first_id + i,
            "name": f"{split}-{i:04d}",
            "split": split,
            "origin": origin,
            "rows": 0,
            "cols": 0,
            "cell_m": 0.0254,
            "meta": meta(i),
        }
        for i in range(n)
    ]


def seed_console(
    engine: Engine,
    *,
    trials: int = 300_000,
    seed: int = 0,
    in_all: int = IN_ALL,
    bank_reps: int = BANK_REPS,
) -> None:
    """The paper-sized database: ratings of the training rooms, the library's pictures and
    diagrams, ``in_all`` machines, the test rooms' bank and the fleet's history."""
    seed_synthetic(engine, rooms=TRAIN, machines=MACHINES, seed=seed)
    rng = stream(seed, "fleet-history")
    first_fleet = TRAIN + TEST + 1
    room = _rooms(TRAIN + 1, TEST, "test", "generated") + _rooms(
        first_fleet, FLEET, "fleet", "fleet"
    )
    per_room = trials // FLEET
    start = dt.datetime.now(dt.UTC) - dt.timedelta(days=1)
    step = dt.timedelta(days=1) / max(1, trials)
    with engine.begin() as conn:
        conn.execute(insert(Room), room)
        _other_machines(conn, in_all - MACHINES)
        _bank(conn, bank_reps, rng)
        sync_sequences(conn)
        decisions, rows = [], []
        n = 0
        for r in range(FLEET):
            arms = rng.integers(1, MACHINES + 1, per_room)
            cov = np.clip(rng.normal(0.4, 0.1, per_room), 0, 1)
            for t in range(per_room):
                when = start + step * (t * FLEET + r)
                did = str(uuid.UUID(int=int(rng.integers(0, 2**63)) << 64 | n))
                decisions.append(
                    {
                        "id": did,
                        "room_id": first_fleet + r,
                        "trial": t + 1,
                        "machine_id": int(arms[t]),
                        "strategy": "neo",
                        "predicted_coverage": 0.5,
                        "score": 0.6,
                        "created_at": when,
                    }
                )
                rows.append(
                    {
                        "room_id": first_fleet + r,
                        "machine_id": int(arms[t]),
                        "decision_id": did,
                        "coverage": float(cov[t]),
                        "created_at": when,
                    }
                )
                n += 1
            if len(rows) >= 50_000 or r == FLEET - 1:
                conn.execute(insert(Decision), decisions)
                conn.execute(insert(Trial), rows)
                decisions, rows = [], []
        picture = _blank_png()  # what the build and fleetrec machines pictures store
        diagram = _blank_png((460, 400))  # what the build stores
        conn.execute(
            update(Machine)
            .where(Machine.in_library.is_(True))
            .values(picture=picture, diagram=diagram)
        )
        conn.execute(insert(RoomPicture).values(
            room_id=first_fleet + 7, machine_id=1, basis="trials", mean=0.5, coverage=0.4,
            png=picture, sha256=hashlib.sha256(picture).hexdigest(),
        ))  # fmt: skip


def _other_machines(conn: Connection, n: int) -> None:
    """``n`` machines out of the library (``old-000000``, ...), each a library machine's
    document: an older build's candidates, with neither picture nor diagram."""
    docs = list(conn.execute(select(Machine.doc).order_by(Machine.id)).scalars())
    for first in range(0, n, 20_000):
        conn.execute(insert(Machine), [
            {"name": f"old-{i:06d}", "doc": docs[i % len(docs)], "in_library": False,
             "sha256": hashlib.sha256(f"old-{i}".encode()).hexdigest(),
             "source_room_id": i % TRAIN + 1, "candidate_index": i}
            for i in range(first, min(n, first + 20_000))
        ])  # fmt: skip


def _bank(conn: Connection, reps: int, rng: np.random.Generator) -> None:
    """``reps`` runs of every library machine on every test room."""
    cov = np.clip(rng.normal(0.6, 0.15, (TEST, MACHINES, reps)), 0.01, 1)
    rows = [
        {"room_id": TRAIN + 1 + r, "machine_id": m + 1, "rep": k, "coverage": float(cov[r, m, k]),
         "seed": 0}
        for r in range(TEST) for m in range(MACHINES) for k in range(reps)
    ]  # fmt: skip
    for first in range(0, len(rows), 50_000):
        conn.execute(insert(BankRun), rows[first : first + 50_000])


def _blank_png(size: tuple[int, int] = (384, 300)) -> bytes:
    """A plain PNG of a stored picture's size."""
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", size, "white").save(buf, format="PNG")
    return buf.getvalue()


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def bench_ui(
    *, repeats: int = 15, url: str | None = None, trials: int = 300_000, bank_reps: int = BANK_REPS
) -> dict[str, Any]:
    """Median and p95 milliseconds and the statements of every page (a fresh database)."""
    from fastapi.testclient import TestClient

    from server import Settings, create_app

    with tempfile.TemporaryDirectory() as tmp:
        db = url or f"sqlite:///{Path(tmp) / 'console.db'}"
        engine = create_db_engine(db)
        upgrade(engine)
        t0 = time.perf_counter()
        seed_console(engine, trials=trials, bank_reps=bank_reps)
        with engine.begin() as conn:
            token = create_token(conn=conn, role="operator", label="bench")
        engine.dispose()
        seeded_s = time.perf_counter() - t0
        base = "http://bench"
        results = []
        with TestClient(create_app(Settings(database_url=db)), base_url=base) as client:
            login(client, base, token)
            state = client.app.state.fleetrec  # type: ignore[attr-defined]
            engines: list[Engine] = list({id(e): e for e in (state.reader, state.engine)}.values())
            seen: list[int] = [0]

            def count(*args: Any) -> None:
                if str(args[2]).strip().upper() not in TRANSACTION_CONTROL:
                    seen[0] += 1

            for e in engines:  # the console reads on the reader; writes (none here) on the engine
                event.listen(e, "before_cursor_execute", count)
            headers = {"Authorization": f"Bearer {token}"}
            for path in PAGES:
                target = path.format(room="fleet-0007")
                t = time.perf_counter()
                first = client.get(target, headers=headers)
                first_ms = (time.perf_counter() - t) * 1000
                if first.status_code != 200:
                    raise RuntimeError(f"{target}: {first.status_code} {first.text[:200]}")
                times = []
                for _ in range(repeats):
                    seen[0] = 0
                    t = time.perf_counter()
                    client.get(target, headers=headers)
                    times.append((time.perf_counter() - t) * 1000)
                results.append(
                    {
                        "page": target,
                        "median_ms": round(statistics.median(times), 1),
                        "p95_ms": round(_percentile(times, 0.95), 1),
                        "first_ms": round(first_ms, 1),
                        "statements": seen[0],
                    }
                )
            for e in engines:
                event.remove(e, "before_cursor_execute", count)
        return {
            "engine": db.split(":", 1)[0],
            "repeats": repeats,
            "seed_s": round(seeded_s, 1),
            "database": {
                "train": TRAIN,
                "test": TEST,
                "fleet": FLEET,
                "trials": trials,
                "machines": MACHINES,
                "machines_in_all": IN_ALL,
                "bank_reps": bank_reps,
            },
            "goal_ms": 200,
            "pages": results,
        }
