"""The console's worlds: a seeded database with some fleet history, a tiny real build, and
logged-in clients."""

from __future__ import annotations

import shutil
from collections.abc import Generator, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import Engine

from fleetrec.build.executor import InlineExecutor
from fleetrec.build.pipeline import run_build
from fleetrec.build.report import BuildReport
from recommend.config import RecommenderConfig
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.services.tokens import create_token
from server.settings import Settings
from tests.server.world import seed_database
from tests.ui.built import TINY
from tests.ui.console import BASE, Console, log_in


def make_console(url: str, tmp: Path) -> Iterator[Console]:
    """A console on the database at ``url``."""
    del tmp
    engine = create_db_engine(url)
    upgrade(engine)
    seed_database(engine)
    with engine.begin() as conn:
        operator = create_token(conn=conn, role="operator", label="alice")
        robot = create_token(conn=conn, role="robot", room_names=["r1", "r2"], label="bot-1")
    settings = Settings(database_url=url, library_ttl_s=0.0, fleet_join_min=3, token_cache_s=0)
    with TestClient(create_app(settings), base_url=BASE) as client:
        yield Console(client, engine, operator, robot)
    engine.dispose()


@pytest.fixture
def console(tmp_path: Path) -> Iterator[Console]:
    """A console on a fresh SQLite database."""
    yield from make_console(f"sqlite:///{tmp_path / 'console.db'}", tmp_path)


@pytest.fixture
def console_any(db_url: str, tmp_path: Path) -> Iterator[Console]:
    """A console on SQLite and on PostgreSQL."""
    yield from make_console(db_url, tmp_path)


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, BuildReport]:
    """The tiny build, once: its SQLite file and its report."""
    path = tmp_path_factory.mktemp("built") / "built.db"
    engine = create_db_engine(f"sqlite:///{path}")
    upgrade(engine)
    report = run_build(engine, TINY, InlineExecutor(), progress=False)
    engine.dispose()
    return path, report


@pytest.fixture
def built_engine(built: tuple[Path, BuildReport], tmp_path: Path) -> Iterator[Engine]:
    """A copy of the tiny build for one test."""
    shutil.copy(built[0], tmp_path / "copy.db")
    e = create_db_engine(f"sqlite:///{tmp_path / 'copy.db'}")
    yield e
    e.dispose()


@pytest.fixture
def built_client(built_engine: Engine) -> Iterator[TestClient]:
    """A logged-in console on the copy of the build."""
    with built_engine.begin() as conn:
        operator = create_token(conn=conn, role="operator", label="alice")
    settings = Settings(
        database_url=str(built_engine.url), library_ttl_s=0.0, token_cache_s=0,
        recommender=RecommenderConfig(min_overlap=1),
    )  # fmt: skip
    with TestClient(create_app(settings), base_url=BASE) as c:
        yield log_in(c, operator)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    """Keep each phase's report on its test (the browser tests photograph failures)."""
    del call
    report = yield
    setattr(item, f"rep_{report.when}", report)
    return report
