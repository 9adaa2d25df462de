"""The API's world: a seeded database (a small library and R), tokens, an in-process client."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import Engine

from server.app import create_app
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.recommend.config import RecommenderConfig
from server.services.tokens import create_token
from server.settings import Settings
from tests.factories import synthetic_library

N_TRAIN, N_MACHINES = 40, 10


def seed_database(engine: Engine, seed: int = 0) -> None:
    """Training rooms with a low-rank R over a small library of random machines."""
    synthetic_library(engine, rooms=N_TRAIN, machines=N_MACHINES, seed=seed)


def seeded_with_operator(url: str) -> str:
    """Upgrade and seed the database at ``url``; a new operator token for it."""
    engine = create_db_engine(url)
    try:
        upgrade(engine)
        seed_database(engine)
        with engine.begin() as conn:
            return create_token(conn=conn, role="operator")
    finally:
        engine.dispose()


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
    settings = Settings(
        database_url=db_url, library_ttl_s=0.0, recommender=RecommenderConfig(fleet_join_min=3)
    )
    with TestClient(create_app(settings)) as client:
        yield World(client, engine, operator, robot)
    engine.dispose()
