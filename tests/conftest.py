"""Shared fixtures: the real maps, and a fresh database per test on SQLite and PostgreSQL."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FLOORPLANS = Path(
    os.environ.get("FLEETREC_FLOORPLANS", REPO.parent / "shared" / "data" / "floorplans")
)


@pytest.fixture(scope="session")
def floorplans_dir() -> Path:
    """The folder of real indoor maps (``../shared/data/floorplans`` beside the checkout)."""
    if not (FLOORPLANS / "index.csv").exists():
        pytest.fail(f"real maps not found at {FLOORPLANS} (set FLEETREC_FLOORPLANS)")
    return FLOORPLANS


PG_ADMIN_URL = os.environ.get("FLEETREC_TEST_PG", "postgresql://postgres@127.0.0.1:5432/postgres")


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


def new_pg_database(admin_url: str) -> str:
    """Create an empty database; return its URL."""
    import uuid

    import psycopg

    name = f"fleetrec_test_{uuid.uuid4().hex[:12]}"
    with psycopg.connect(admin_url, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    return admin_url.rsplit("/", 1)[0] + f"/{name}"


def drop_pg_database(admin_url: str, url: str) -> None:
    """Drop a database made by ``new_pg_database``."""
    import psycopg

    name = url.rsplit("/", 1)[1]
    with psycopg.connect(admin_url, autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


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
