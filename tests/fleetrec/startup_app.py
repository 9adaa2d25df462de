"""An app for the supervisor's tests whose start-up fails while a file exists.

``create_app`` (uvicorn --factory) reads the file's path from ``FLEETREC_TEST_FAIL_WHILE``.
"""

from __future__ import annotations

import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI


def create_app() -> FastAPI:
    """A ``/health`` app; its lifespan raises while ``$FLEETREC_TEST_FAIL_WHILE`` exists."""
    flag = Path(os.environ["FLEETREC_TEST_FAIL_WHILE"])

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if flag.exists():
            raise RuntimeError(f"start-up refused while {flag} exists")
        yield

    app = FastAPI(lifespan=lifespan)

    @app.get("/health")
    async def health() -> dict[str, int]:
        """Alive, and which process answered."""
        return {"pid": os.getpid()}

    return app
