"""The API's fixtures: a seeded database and its tokens, and the app on it in-process."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from recommend.config import RecommenderConfig
from server.app import create_app
from server.db.engine import create_db_engine
from server.library import load_training
from server.settings import Settings
from tests.server.world import SERVED_CONFIG, Served, Tokens, World, seed


@pytest.fixture
def seeded(db_url: str) -> Tokens:
    """The database at ``db_url`` upgraded and seeded; an operator and a robot of r1 and r2."""
    return seed(db_url)


@pytest.fixture
def world(db_url: str, seeded: Tokens) -> Iterator[World]:
    engine = create_db_engine(db_url)
    settings = Settings(
        database_url=db_url, library_ttl_s=0.0, recommender=RecommenderConfig(fleet_join_min=3)
    )
    with TestClient(create_app(settings)) as client:
        yield World(client, engine, seeded.operator, seeded.robot)
    engine.dispose()


@pytest.fixture
def served(db_url: str, seeded: Tokens) -> Iterator[Served]:
    """The app on a seeded database (no fleet room joins R), an operator, R and the library."""
    engine = create_db_engine(db_url)
    with engine.connect() as conn:
        training = load_training(conn)
    engine.dispose()
    settings = Settings(database_url=db_url, library_ttl_s=0.0, recommender=SERVED_CONFIG)
    with TestClient(create_app(settings)) as client:
        op = {"Authorization": f"Bearer {seeded.operator}"}
        yield Served(client, op, training.R, training.machine_ids)
