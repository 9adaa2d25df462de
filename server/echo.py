"""A bare FastAPI echo (pydantic in, JSON out): the ceiling the benchmark compares the API with."""

from __future__ import annotations

from fastapi import FastAPI
from pydantic import BaseModel


class Echo(BaseModel):
    """What the echo takes and gives back."""

    room_id: str
    coverage: float = 0.0


def create_echo_app() -> FastAPI:
    """The echo app (uvicorn --factory)."""
    app = FastAPI(title="echo")

    @app.post("/echo")
    async def echo(body: Echo) -> Echo:
        """Return the body."""
        return body

    @app.get("/health")
    async def health() -> dict[str, str]:
        """Alive."""
        return {"status": "ok"}

    return app
