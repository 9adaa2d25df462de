"""``create_app(settings)``: the fleet server; no import-time globals."""

from __future__ import annotations

import contextlib
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import anyio
from fastapi import APIRouter, FastAPI, Response
from fastapi.responses import JSONResponse
from sqlalchemy import Engine, text
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.ext.asyncio import AsyncEngine
from sqlalchemy.pool import NullPool

from server.bodies import BodyLimitMiddleware, JSONRoute
from server.db import BEGIN_MODE, create_async_db_engine, create_db_engine, sqlite_writer_lock
from server.deps import AppState, Caller, StateDep, TokenCache
from server.errors import install_error_handlers
from server.groupcommit import GroupCommit
from server.library import LibraryCache
from server.metrics import Metrics, install_metrics
from server.openapi import AUTH_ERRORS, SERVICE_ERRORS, install_openapi
from server.routes import operators, robots
from server.services import Job, TrialBatch, warm_up
from server.settings import Settings
from server.throttle import TokenBuckets
from server.ui import (
    html_error,
    install_console_redirect,
    install_ui,
    start_reckoning,
    stop_drawer,
    stop_slow_work,
)


def _pool_for(url: str, lock_timeout_s: float) -> dict[str, Any]:
    """SQLite: one connection per process (more would only queue on its one write lock).

    PostgreSQL: no ping before each checkout (a round trip per request); a connection that broke
    (a database restart) fails its request with a 503, which robots retry, and is replaced.
    Waiting for a connection, or for a lock (SQLite's busy timeout, PostgreSQL's
    ``lock_timeout``), ends after ``lock_timeout_s`` (503).
    """
    if url.startswith("sqlite"):
        return {"pool_size": 1, "max_overflow": 0, "pool_timeout": lock_timeout_s,
                "sqlite_busy_timeout_s": lock_timeout_s}  # fmt: skip
    options = f"-c lock_timeout={_ms(lock_timeout_s)}"
    return {"pool_size": 10, "max_overflow": 20, "pool_pre_ping": False,
            "pool_timeout": lock_timeout_s, "connect_args": {"options": options}}  # fmt: skip


def _ms(seconds: float) -> int:
    """PostgreSQL's milliseconds for a wait in seconds (at least 1: 0 would wait for ever)."""
    return max(1, int(seconds * 1000))


def _reader_for(url: str, lock_timeout_s: float, engine: Engine) -> Engine:
    """SQLite: a pool of readers of its own (WAL readers never wait for the writer)."""
    if not url.startswith("sqlite"):
        return engine
    return create_db_engine(url, pool_size=4, max_overflow=4, pool_timeout=lock_timeout_s,
                            sqlite_busy_timeout_s=lock_timeout_s)  # fmt: skip


HOT_PATH_SETTINGS = {"random_page_cost": "1.1"}
"""PostgreSQL settings of the hot path's connections. Every statement there looks rows up by a
key; with the default cost of a random page (4, for spinning disks) the planner scans a table
whose statistics are stale (a young database, before autovacuum has analysed the decisions it
grows by) rather than use its index: 3 ms instead of 0.2 for 32 decisions of 6,400."""


def _async_engines(cfg: Settings) -> tuple[AsyncEngine, AsyncEngine, int]:
    """The hot path's engines (writer, reader) and its commit lanes.

    SQLite: one writer connection (its one write lock) and one lane, readers of their own.
    PostgreSQL: one engine, a connection per lane and a few for the machine documents' reads.
    """
    url, wait = cfg.database_url, cfg.lock_timeout_s
    if url.startswith("sqlite"):
        writer = create_async_db_engine(url, pool_size=1, max_overflow=0, pool_timeout=wait,
                                        sqlite_busy_timeout_s=wait)  # fmt: skip
        reader = create_async_db_engine(url, pool_size=4, max_overflow=4, pool_timeout=wait,
                                        sqlite_busy_timeout_s=wait)  # fmt: skip
        return writer, reader, 1
    lanes = cfg.commit_lanes
    engine = create_async_db_engine(
        url, pool_size=lanes + 4, max_overflow=8, pool_timeout=wait,
        connect_args={"server_settings": {**HOT_PATH_SETTINGS, "lock_timeout": str(_ms(wait))}},
    )  # fmt: skip
    return engine, engine, lanes


CONSOLE_NICE = 19
"""The console's worker runs at the lowest CPU priority (``os.nice``): the robots' workers
get the cores whenever they want them."""


def create_console_app(settings: Settings | None = None) -> FastAPI:
    """The console's worker (``fleetrec serve --console-port``): this process lowered to the
    lowest CPU priority, then the whole app, console included (uvicorn --factory)."""
    os.nice(CONSOLE_NICE)  # before any thread starts: the drawing threads inherit it
    return create_app(settings, console=True)


def create_app(settings: Settings | None = None, *, console: bool | None = None) -> FastAPI:
    """The app; ``settings`` default to the ``FLEETREC_*`` environment (uvicorn --factory).

    ``console``: whether it serves the console's pages; by default unless ``console_port``
    gives the console a worker of its own, in which case ``/ui`` redirects there."""
    cfg = settings or Settings()
    if console is None:
        console = cfg.console_port is None
    cfg.recommender.check_strategies()  # a configuration no strategy can run is refused here
    metrics = Metrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        pool = _pool_for(cfg.database_url, cfg.lock_timeout_s)
        engine = create_db_engine(cfg.database_url, **pool)
        reader = _reader_for(cfg.database_url, cfg.lock_timeout_s, engine)
        loader = create_db_engine(cfg.database_url, poolclass=NullPool)  # R's reloads, apart
        tokens = TokenCache(cfg.token_cache_s)
        library = LibraryCache(loader, cfg)
        writes = anyio.CapacityLimiter(pool["pool_size"] + pool["max_overflow"])
        awriter, areader, lanes = _async_engines(cfg)
        sqlite = cfg.database_url.startswith("sqlite")
        writer_lock = sqlite_writer_lock(cfg.database_url)  # the processes' turns at SQLite
        hot: GroupCommit[Job] = GroupCommit(
            awriter, TrialBatch(library, cfg), lanes=lanes, batch_max=cfg.commit_batch_max,
            wait_s=cfg.lock_timeout_s, options={BEGIN_MODE: "IMMEDIATE"} if sqlite else None,
            linger_s=cfg.commit_linger_s, lock=writer_lock,
        )  # fmt: skip
        app.state.fleetrec = AppState(
            cfg, engine, library, metrics, tokens, reader, writes, hot, areader,
            logins=TokenBuckets(cfg.ui_login_burst, cfg.ui_login_per_s),
        )  # fmt: skip
        with contextlib.suppress(SQLAlchemyError):  # a database not built yet: on first use
            # R and the kNN's kernels, before the first request (on a thread: not on the loop)
            await anyio.to_thread.run_sync(lambda: warm_up(library.get(), cfg))
            if console:  # the fleet's regret, on the console's thread for it, in the background
                await anyio.to_thread.run_sync(lambda: start_reckoning(app.state.fleetrec))
        hot.start()
        try:
            yield
        finally:
            await hot.stop()
            await anyio.to_thread.run_sync(lambda: stop_drawer(engine))
            await anyio.to_thread.run_sync(lambda: stop_slow_work(app.state.fleetrec))
            if writer_lock is not None:
                writer_lock.close()
            await awriter.dispose()
            await areader.dispose()
            engine.dispose()
            reader.dispose()
            loader.dispose()

    app = FastAPI(
        title="fleetrec",
        version="0.1.0",
        lifespan=lifespan,
        description="Which state machine should each robot of the fleet run next?",
        docs_url=None, redoc_url=None, openapi_url=None,  # the document is for operators only
    )  # fmt: skip
    install_error_handlers(app, html=html_error)
    app.add_middleware(BodyLimitMiddleware, max_bytes=cfg.max_body_bytes)
    install_metrics(app, metrics)
    app.include_router(robots.router)
    app.include_router(operators.router)
    if console:
        install_ui(app)
    else:
        assert cfg.console_port is not None
        install_console_redirect(app, cfg.console_port)

    service = APIRouter(tags=["service"], route_class=JSONRoute)

    @service.get("/health", responses=SERVICE_ERRORS)
    async def health(state: StateDep) -> dict[str, str]:
        """Alive, and the database answers (a read: it does not wait for SQLite's write lock)."""
        await state.read(_ping, engine=state.reader)
        return {"status": "ok"}

    @service.get(
        "/metrics",
        response_class=Response,
        responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}},
                   **SERVICE_ERRORS, **AUTH_ERRORS},
    )  # fmt: skip
    async def get_metrics(state: StateDep, caller: Caller) -> Response:
        """Prometheus text format: requests, latencies, decisions, reports."""
        caller.require_operator()
        return state.metrics.render()

    @service.get("/openapi.json", include_in_schema=False)
    async def get_openapi_document(caller: Caller) -> JSONResponse:
        """The API's OpenAPI document, for operators (load it into any OpenAPI viewer)."""
        caller.require_operator()
        return JSONResponse(app.openapi())

    app.include_router(service)
    install_openapi(app)
    return app


def _ping(engine: Engine) -> None:
    with engine.connect() as conn:
        conn.execute(text("SELECT 1"))
