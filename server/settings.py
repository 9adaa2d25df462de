"""The service's settings: ``FLEETREC_*`` variables, built when the app or the CLI starts."""

from __future__ import annotations

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

DEFAULT_DATABASE_URL = "sqlite:///fleetrec.db"


class Settings(BaseSettings):
    """Settings of the fleet server and the offline jobs that share its database."""

    model_config = SettingsConfigDict(env_prefix="FLEETREC_", extra="ignore", frozen=True)

    database_url: str = Field(
        DEFAULT_DATABASE_URL,
        description="SQLAlchemy URL: sqlite:///FILE (default) or postgresql://USER@HOST/DB",
    )
