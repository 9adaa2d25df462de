"""What routes receive: the app's state and the caller's principal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Header, Request
from sqlalchemy import Engine

from server.library import LibraryCache
from server.metrics import Metrics
from server.services.tokens import Principal, authenticate
from server.settings import Settings


@dataclass
class AppState:
    """Everything one app instance owns, built in its lifespan."""

    settings: Settings
    engine: Engine
    library: LibraryCache
    metrics: Metrics


def get_state(request: Request) -> AppState:
    """The app's state."""
    state: AppState = request.app.state.fleetrec
    return state


State = Annotated[AppState, Depends(get_state)]


def get_principal(state: State, authorization: Annotated[str | None, Header()] = None) -> Principal:
    """The caller, from its bearer token (401 without a valid one)."""
    with state.engine.connect() as conn:
        return authenticate(conn=conn, authorization=authorization)


Caller = Annotated[Principal, Depends(get_principal)]
