"""The service's settings: ``FLEETREC_*`` variables, built when the app or the CLI starts."""

from __future__ import annotations

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

DEFAULT_DATABASE_URL = "sqlite:///fleetrec.db"


class Settings(BaseSettings):
    """Settings of the fleet server and the offline jobs that share its database.

    The recommender's defaults are the ones the paper-scale experiment chose on training rooms
    (docs/results): k = 50, c = 0, a noise floor of 0.024 (sd 0.154).
    """

    model_config = SettingsConfigDict(env_prefix="FLEETREC_", extra="ignore", frozen=True)

    database_url: str = Field(
        DEFAULT_DATABASE_URL,
        description="SQLAlchemy URL: sqlite:///FILE (default) or postgresql://USER@HOST/DB",
    )
    strategy: str = Field("neo", description="strategy of a room no operator has set one for")
    knn_k: int = Field(50, ge=1, description="neighbours of the kNN recommender")
    min_overlap: int = Field(
        10, ge=1, description="machines a neighbour must share with the room (docs/results/fleet)"
    )
    exploration_c: float = Field(0.0, ge=0, description="exploration scale c of the bandits")
    noise_floor: float = Field(0.024, gt=0, description="floor under a machine's run variance")
    scale_rooms: bool = Field(True, description="bring rooms outside R's level range to it")
    fleet_join_min: int = Field(
        30, ge=1, description="measured machines after which a fleet room joins R"
    )
    token_cache_s: float = Field(
        30.0, ge=0, description="seconds a server trusts a token it has checked (revocation lag)"
    )
    library_ttl_s: float = Field(
        10.0, ge=0, description="seconds a server keeps R before reloading it"
    )
    max_body_bytes: int = Field(
        1_048_576, ge=1024, description="largest request body accepted (413 beyond it)"
    )
    lock_timeout_s: float = Field(
        5.0, gt=0, description="seconds a write waits for the database (SQLite's write lock, a "
        "pooled connection) before it is answered 503 with Retry-After",
    )  # fmt: skip
