"""The robots' world: the real app in-process on a seeded database, and an operator token."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass

import httpx
from sqlalchemy import Engine

from server.app import create_app
from server.settings import Settings


@dataclass
class Server:
    """A seeded database, the app's settings and an operator token."""

    engine: Engine
    settings: Settings
    operator: str

    @asynccontextmanager
    async def http(self, transport: httpx.AsyncBaseTransport | None = None) -> AsyncIterator[
        httpx.AsyncClient
    ]:  # fmt: skip
        """An httpx client on the app in-process (its lifespan run), or on ``transport``."""
        app = create_app(self.settings)
        async with app.router.lifespan_context(app):
            t = transport or httpx.ASGITransport(app=app)
            async with httpx.AsyncClient(transport=t, base_url="http://fleet") as client:
                yield client
