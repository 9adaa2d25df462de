"""An app for the supervisor's tests whose start-up fails while a file exists.

``create_app`` (uvicorn --factory) reads the file's path from ``FLEETREC_TEST_FAIL_WHILE``; with
``FLEETREC_TEST_WARM_DIR`` its start-up takes ``FLEETREC_TEST_START_S`` seconds and then writes
``warm-<pid>`` there.
"""

from __future__ import annotations

import asyncio
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI


def create_app() -> FastAPI:
    """A ``/health`` app; its lifespan raises while ``$FLEETREC_TEST_FAIL_WHILE`` exists."""
    flag = Path(os.environ["FLEETREC_TEST_FAIL_WHILE"])
    warm_dir = os.environ.get("FLEETREC_TEST_WARM_DIR")

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if flag.exists():
            raise RuntimeError(f"start-up refused while {flag} exists")
        if warm_dir:
            await asyncio.sleep(float(os.environ.get("FLEETREC_TEST_START_S", "0")))
            (Path(warm_dir) / f"warm-{os.getpid()}").touch()
        yield

    app = FastAPI(lifespan=lifespan)

    @app.get("/health")
    async def health() -> dict[str, int]:
        """Alive, and which process answered."""
        return {"pid": os.getpid()}

    return app
