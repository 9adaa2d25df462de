"""The service's settings: ``FLEETREC_*`` variables, built when the app or the CLI starts."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from recommend import RecommenderConfig

DEFAULT_DATABASE_URL = "sqlite:///fleetrec.db"

CacheSeconds = Annotated[float, Field(ge=0)]
"""Seconds a server keeps what it has read before it reads it again (0: every time)."""
Duration = Annotated[float, Field(gt=0)]
"""Seconds, more than none."""
Count = Annotated[int, Field(ge=1)]
"""One or more."""
SizeLimit = Annotated[int, Field(ge=1024)]
"""The most bytes (or pixels) of something the server accepts: at least 1024."""


class Settings(BaseSettings):
    """Settings of the fleet server and the offline jobs that share its database.

    ``recommender`` is the one recommender configuration (``recommend.config``); its fields
    are the variables ``FLEETREC_RECOMMENDER__<FIELD>``, e.g. ``FLEETREC_RECOMMENDER__K=50``.
    """

    model_config = SettingsConfigDict(
        env_prefix="FLEETREC_", env_nested_delimiter="__", extra="ignore", frozen=True
    )

    database_url: str = Field(
        DEFAULT_DATABASE_URL,
        description="SQLAlchemy URL: sqlite:///FILE (default) or postgresql://USER@HOST/DB",
    )
    recommender: RecommenderConfig = Field(
        default_factory=RecommenderConfig, description="what the recommender runs"
    )
    token_cache_s: CacheSeconds = Field(
        30.0, description="seconds a server trusts a token it has checked (revocation lag)"
    )
    library_ttl_s: CacheSeconds = Field(
        10.0, description="seconds a server keeps R before reloading it"
    )
    ui_session_s: Duration = Field(
        8 * 3600.0, description="seconds a console login lasts (the session's expiry)"
    )
    ui_login_burst: Count = Field(
        10, description="console login attempts a client address may make at once"
    )
    ui_login_per_s: float = Field(
        1.0, gt=0, description="console login attempts a client address regains a second"
    )
    ui_max_upload_bytes: SizeLimit = Field(
        1024 * 1024, description="largest form the console accepts (413 above it)"
    )
    ui_quiet_s: Duration = Field(
        600.0, description="seconds after which an open decision counts as a quiet robot"
    )
    max_body_bytes: SizeLimit = Field(
        1_048_576, description="largest request body accepted (413 beyond it)"
    )
    max_map_bytes: SizeLimit = Field(
        512 * 1024, description="largest room map (image bytes, before base64) that POST /rooms "
        "accepts (413 beyond it; the body limit applies too)",
    )  # fmt: skip
    max_map_pixels: SizeLimit = Field(
        16_000_000, description="most pixels of a room map, and of its resampling (413)"
    )
    console_port: int | None = Field(
        None, ge=1, le=65535, description="a port of its own for the console, served by a "
        "worker of its own at the lowest CPU priority (the robots' port then redirects /ui to "
        "it); unset: the console is served beside the robots",
    )  # fmt: skip
    lock_timeout_s: Duration = Field(
        5.0, description="seconds a write waits for the database (SQLite's write lock, a pooled "
        "connection) before it is answered 503 with Retry-After",
    )  # fmt: skip
    commit_lanes: int = Field(
        1, ge=1, le=16, description="transactions of robots' reports and decisions a server "
        "process runs at once on PostgreSQL (SQLite: always 1, its one writer)",
    )  # fmt: skip
    commit_batch_max: Count = Field(
        256, description="most reports and decisions committed in one transaction"
    )
    commit_linger_s: float = Field(
        0.002, ge=0, le=1.0, description="seconds a commit lane, after a batch of 8 or more, "
        "waits for half as many robots to be back before it commits the few queued (0: never)",
    )  # fmt: skip
