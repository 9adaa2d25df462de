"""The robots' fixture: the real app in-process on a seeded database."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from server.db.engine import create_db_engine
from server.settings import Settings
from tests.robot_client.world import Server
from tests.server.world import seed


@pytest.fixture
def server(db_url: str) -> Iterator[Server]:
    operator = seed(db_url).operator
    engine = create_db_engine(db_url)
    yield Server(engine, Settings(database_url=db_url, library_ttl_s=0.0), operator)
    engine.dispose()
