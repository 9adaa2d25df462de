"""``create_app(settings)``: the fleet server; no import-time globals."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Response
from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.pool import NullPool

from server.db.engine import create_db_engine
from server.deps import AppState, Caller, State, TokenCache
from server.errors import install_error_handlers
from server.library import LibraryCache
from server.metrics import Metrics, install_metrics
from server.routes import operators, robots
from server.services.decisions import warm_up
from server.settings import Settings


def _pool_for(url: str) -> dict[str, Any]:
    """SQLite: one connection per process (more would only queue on its one write lock).

    PostgreSQL: no ping before each checkout (a round trip per request); a connection that broke
    (a database restart) fails its request with a 503, which robots retry, and is replaced.
    """
    if url.startswith("sqlite"):
        return {"pool_size": 1, "max_overflow": 0, "pool_timeout": 60}
    return {"pool_size": 10, "max_overflow": 20, "pool_pre_ping": False}


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app; ``settings`` default to the ``FLEETREC_*`` environment (uvicorn --factory)."""
    cfg = settings or Settings()
    cfg.recommender.check_strategies()  # a configuration no strategy can run is refused here
    metrics = Metrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        engine = create_db_engine(cfg.database_url, **_pool_for(cfg.database_url))
        loader = create_db_engine(cfg.database_url, poolclass=NullPool)  # R's reloads, apart
        tokens = TokenCache(cfg.token_cache_s)
        library = LibraryCache(loader, cfg)
        app.state.fleetrec = AppState(cfg, engine, library, metrics, tokens)
        with contextlib.suppress(SQLAlchemyError):  # a database not built yet: on first use
            warm_up(library.get(), cfg)  # R and the kNN's kernels, before the first request
        try:
            yield
        finally:
            engine.dispose()
            loader.dispose()

    app = FastAPI(
        title="fleetrec",
        version="0.1.0",
        lifespan=lifespan,
        description="Which state machine should each robot of the fleet run next?",
    )
    install_error_handlers(app)
    install_metrics(app, metrics)
    app.include_router(robots.router)
    app.include_router(operators.router)

    @app.get("/health", tags=["service"])
    def health(state: State) -> dict[str, str]:
        """Alive, and the database answers."""
        with state.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        return {"status": "ok"}

    @app.get("/metrics", tags=["service"], response_class=Response)
    def get_metrics(state: State, caller: Caller) -> Response:
        """Prometheus text format: requests, latencies, decisions, reports."""
        caller.require_operator()
        return state.metrics.render()

    return app
