"""Fresh PostgreSQL databases for the tests, made and dropped on the suite's server.

The suite's server is its own throwaway one (``tests.pgserver``), or the one that
``FLEETREC_TEST_PG`` names (an admin URL such as ``postgresql://postgres@127.0.0.1:5432/postgres``).
"""

from __future__ import annotations

import os

EXTERNAL_PG_URL = os.environ.get("FLEETREC_TEST_PG") or None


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
