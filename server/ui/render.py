"""The console's templates and the page context every template gets."""

from __future__ import annotations

import datetime as dt
import time
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

from fastapi import Request
from fastapi.templating import Jinja2Templates
from starlette.responses import Response

from server.deps import AppState
from server.services import Principal, csrf_token

T = TypeVar("T")
HERE = Path(__file__).parent
NAV = (
    ("overview", "Overview"),
    ("rooms", "Rooms"),
    ("machines", "Machines"),
    ("matrix", "Rating matrix"),
    ("strategies", "Strategies"),
    ("activity", "Activity"),
    ("tokens", "Tokens"),
    ("audit", "Audit"),
)


def _when(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, str):
        value = dt.datetime.fromisoformat(value)
    return str(value.strftime("%Y-%m-%d %H:%M:%S"))


def _num(value: Any, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


@cache
def templates() -> Jinja2Templates:
    """The console's Jinja2 templates (autoescaped), built once per process."""
    t = Jinja2Templates(directory=str(HERE / "templates"))
    t.env.filters["when"] = _when
    t.env.filters["num"] = _num
    t.env.globals["NAV"] = NAV
    return t


def page(
    request: Request,
    name: str,
    context: dict[str, Any] | None = None,
    *,
    status: int = 200,
    user: Principal | None = None,
    active: str = "",
) -> Response:
    """Render template ``name`` with the caller, its CSRF token and ``context``."""
    session = request.cookies.get("fleetrec_session") if user is not None else None
    ctx = {"user": user, "csrf": csrf_token(session) if session else "", "active": active}
    ctx.update(context or {})
    return templates().TemplateResponse(request, name, ctx, status_code=status)


def kept(state: AppState, key: str, tag: str) -> Any:
    """The value ``keyed`` keeps under ``key`` if it was computed for ``tag``, else None."""
    hit = state.memo.get(key)
    return hit[1][1] if hit is not None and hit[1][0] == tag else None


def keyed(state: AppState, key: str, tag: str, compute: Callable[[], T]) -> T:
    """``compute()``, or the value kept under ``key`` if it was computed for the same ``tag``."""
    value: T | None = kept(state, key, tag)
    if value is not None:
        return value
    out = compute()
    state.memo[key] = (time.monotonic(), (tag, out))
    return out
