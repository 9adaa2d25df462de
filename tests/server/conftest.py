"""The API's world: a seeded database (a small library and R), tokens, an in-process client."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import Engine, insert

from server.app import create_app
from server.db.engine import create_db_engine, sync_sequences
from server.db.migrate import upgrade
from server.db.models import Machine, Rating, Room
from server.services.tokens import create_token
from server.settings import Settings
from simulator.randmachine import random_machines

N_TRAIN, N_MACHINES = 40, 10


def seed_database(engine: Engine, seed: int = 0) -> np.ndarray:
    """Training rooms with a low-rank R over a library of random machines; returns R."""
    rng = np.random.default_rng(seed)
    R = np.clip(rng.random((N_TRAIN, 2)) @ rng.random((2, N_MACHINES)) * 0.6 + 0.05, 0, 1)
    with engine.begin() as conn:
        conn.execute(insert(Room), [
            {"id": i + 1, "name": f"train-{i:04d}", "split": "train", "origin": "generated",
             "rows": 0, "cols": 0, "cell_m": 0.0254, "meta": "{}"} for i in range(N_TRAIN)
        ])  # fmt: skip
        docs = [m.to_json(indent=None) for m in random_machines(N_MACHINES, seed)]
        conn.execute(insert(Machine), [
            {"id": j + 1, "name": f"lib-{j:03d}", "doc": d, "in_library": True,
             "sha256": hashlib.sha256(d.encode()).hexdigest()} for j, d in enumerate(docs)
        ])  # fmt: skip
        conn.execute(insert(Rating), [
            {"room_id": i + 1, "machine_id": j + 1, "coverage": float(R[i, j]), "runs": 1,
             "seed": 0}
            for i in range(N_TRAIN) for j in range(N_MACHINES)
        ])  # fmt: skip
        sync_sequences(conn)
    return R


@dataclass
class World:
    """A client on a seeded database, and its tokens."""

    client: TestClient
    engine: Engine
    operator: str
    robot: str

    def auth(self, token: str) -> dict[str, str]:
        """Headers for a token."""
        return {"Authorization": f"Bearer {token}"}

    @property
    def op(self) -> dict[str, str]:
        """Operator headers."""
        return self.auth(self.operator)

    @property
    def bot(self) -> dict[str, str]:
        """Headers of the robot of rooms r1 and r2."""
        return self.auth(self.robot)


@pytest.fixture
def world(db_url: str) -> Iterator[World]:
    engine = create_db_engine(db_url)
    upgrade(engine)
    seed_database(engine)
    with engine.begin() as conn:
        operator = create_token(conn=conn, role="operator")
        robot = create_token(conn=conn, role="robot", room_names=["r1", "r2"])
    settings = Settings(database_url=db_url, library_ttl_s=0.0, fleet_join_min=3)
    with TestClient(create_app(settings)) as client:
        yield World(client, engine, operator, robot)
    engine.dispose()


def body(r: object) -> dict[str, object]:
    """The JSON of a response."""
    return json.loads(r.content)  # type: ignore[attr-defined, no-any-return]
