"""The schema is Alembic's: an empty database upgrades to head, and the models match it."""

from __future__ import annotations

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from server.db.engine import DatabaseURLError, create_db_engine, normalise_url
from server.db.migrate import current_revision, head_revision, upgrade
from server.db.models import Base


def test_upgrade_empty_database_to_head_and_models_match(db_url: str) -> None:
    engine = create_db_engine(db_url)
    assert current_revision(engine) is None
    assert upgrade(engine) == head_revision()
    tables = set(inspect(engine).get_table_names())
    assert {"rooms", "machines", "ratings", "bank_runs", "builds", "build_batches", "decisions",
            "trials", "tokens", "token_rooms", "run_settings"} <= tables  # fmt: skip
    with engine.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []
    assert upgrade(engine) == head_revision()  # idempotent
    engine.dispose()


def test_urls_are_normalised_and_bad_ones_refused() -> None:
    assert normalise_url("postgresql://u@h/db").startswith("postgresql+psycopg://")
    assert normalise_url("postgres://u@h/db").startswith("postgresql+psycopg://")
    assert normalise_url("sqlite:///x.db") == "sqlite:///x.db"
    with pytest.raises(DatabaseURLError, match="not a database URL"):
        normalise_url("::nonsense")
    with pytest.raises(DatabaseURLError, match="only sqlite"):
        normalise_url("mysql://root@localhost/x")
