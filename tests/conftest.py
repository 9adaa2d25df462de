"""Shared fixtures: the real maps, and a fresh database per test on SQLite and PostgreSQL."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.databases import PG_ADMIN_URL, drop_pg_database, new_pg_database
from tests.paths import FLOORPLANS


@pytest.fixture(scope="session")
def floorplans_dir() -> Path:
    """The folder of real indoor maps (``../shared/data/floorplans`` beside the checkout)."""
    if not (FLOORPLANS / "index.csv").exists():
        pytest.fail(f"real maps not found at {FLOORPLANS} (set FLEETREC_FLOORPLANS)")
    return FLOORPLANS


@pytest.fixture(scope="session")
def pg_admin() -> str:
    """The PostgreSQL server the suite creates its databases on (fails loudly if it is down)."""
    import psycopg

    try:
        with psycopg.connect(PG_ADMIN_URL, connect_timeout=5) as conn:
            conn.execute("SELECT 1")
    except psycopg.OperationalError as exc:
        pytest.fail(f"PostgreSQL is not reachable at {PG_ADMIN_URL}: {exc}")
    return PG_ADMIN_URL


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
