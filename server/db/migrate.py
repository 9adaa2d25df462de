"""Bring any database to the newest schema with Alembic, from the installed package."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Engine

MIGRATIONS_DIR = Path(str(files("migrations")))
"""The Alembic environment and versions: the top-level ``migrations`` package, shipped in the
wheel beside ``server``."""


def alembic_config() -> Config:
    """An Alembic config pointing at our migrations, whatever the working directory."""
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    return cfg


def upgrade(engine: Engine, revision: str = "head") -> str | None:
    """Upgrade the engine's database to ``revision``; return the revision now in force."""
    cfg = alembic_config()
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, revision)
    return current_revision(engine)


def current_revision(engine: Engine) -> str | None:
    """The database's schema revision (None for an empty database)."""
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def head_revision() -> str | None:
    """The newest revision the package knows."""
    return ScriptDirectory.from_config(alembic_config()).get_current_head()
