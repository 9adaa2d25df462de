"""Shared fixtures: the real maps, and a fresh database per test on SQLite and PostgreSQL."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.databases import EXTERNAL_PG_URL, drop_pg_database, new_pg_database
from tests.paths import FLOORPLANS
from tests.pgserver import ThrowawayPostgres, postgres_bindir
from tests.system import require


@pytest.fixture(scope="session")
def floorplans_dir() -> Path:
    """The folder of real indoor maps shipped in the repository (``data/floorplans``)."""
    assert (FLOORPLANS / "index.csv").exists(), f"the repository's maps are missing: {FLOORPLANS}"
    return FLOORPLANS


def throwaway_postgres(*, durable: bool = False) -> ThrowawayPostgres:
    """A new, not yet started server of the suite's own (skips if PostgreSQL is not installed)."""
    bindir = postgres_bindir()
    require(bindir is not None, "PostgreSQL's initdb and pg_ctl", "postgresql")
    assert bindir is not None
    return ThrowawayPostgres(bindir, durable=durable)


@pytest.fixture(scope="session")
def pg_admin() -> Iterator[str]:
    """The admin URL of the suite's PostgreSQL: its own throwaway server (one per test process),
    or the server ``FLEETREC_TEST_PG`` names."""
    if EXTERNAL_PG_URL is not None:
        import psycopg

        try:
            with psycopg.connect(EXTERNAL_PG_URL, connect_timeout=5) as conn:
                conn.execute("SELECT 1")
        except psycopg.OperationalError as exc:
            pytest.fail(f"FLEETREC_TEST_PG={EXTERNAL_PG_URL} is not reachable: {exc}")
        yield EXTERNAL_PG_URL
        return
    server = throwaway_postgres()
    try:
        yield server.start()
    finally:
        server.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A fresh, empty database per test: a new SQLite file, or a new PostgreSQL database."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'fleetrec.db'}"
        return
    admin = request.getfixturevalue("pg_admin")
    url = new_pg_database(admin)
    try:
        yield url
    finally:
        drop_pg_database(admin, url)


@pytest.fixture
def pg_url(pg_admin: str) -> Iterator[str]:
    """A fresh, empty PostgreSQL database (for what only PostgreSQL has)."""
    url = new_pg_database(pg_admin)
    try:
        yield url
    finally:
        drop_pg_database(pg_admin, url)


@pytest.fixture
def own_pg() -> Iterator[ThrowawayPostgres]:
    """A started PostgreSQL server for this test alone, that the test may crash and restart
    (with PostgreSQL's durable defaults)."""
    server = throwaway_postgres(durable=True)
    try:
        server.start()
        yield server
    finally:
        server.stop()


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto``: one test process more than the cores, since the system tests spend much of
    their time waiting on the servers and tools they start."""
    return (os.cpu_count() or 1) + 1


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The slow tests first (a stable sort: each group keeps its order), so that the test
    processes share out the long ones at the start and finish together on the short ones."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_configure(config: pytest.Config) -> None:
    """Fill numba's cache once, before xdist's workers start (they then load the kernels)."""
    if not hasattr(config, "workerinput") and config.getoption("numprocesses", None):
        from tests.numba_cache import warm

        warm()
