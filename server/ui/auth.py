"""The console's login: a session cookie for an operator token, CSRF tokens, the Origin check.

Cookies are honoured under ``/ui`` only (the cookie's path, and only these dependencies read
it); the JSON API stays bearer-only. Every POST under ``/ui`` must come from this origin and
carry its session's CSRF token (the login form: its pre-session cookie's).
"""

from __future__ import annotations

import secrets
from collections.abc import AsyncIterator
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, Depends, Request
from fastapi.responses import RedirectResponse, Response
from sqlalchemy import Engine
from starlette.datastructures import FormData

from server.db import write_transaction
from server.deps import StateDep
from server.errors import DomainError, ForbiddenError, TooLargeError, UnauthorizedError
from server.services import Principal, create_session, csrf_ok, csrf_token, end_session, record
from server.services import session_principal as lookup
from server.throttle import retry_after
from server.ui import forms
from server.ui.render import page

SESSION_COOKIE = "fleetrec_session"
LOGIN_COOKIE = "fleetrec_login"
MAX_SECRET = 256
"""Characters of a token or a CSRF token the login form reads at all (tokens are 47)."""
router = APIRouter(prefix="/ui", include_in_schema=False)


class LoginRequiredError(DomainError, status=401, code="login_required"):
    """A console page without a live session: the browser is sent to the login form."""


def _same_origin(request: Request) -> bool:
    sent = request.headers.get("origin") or request.headers.get("referer")
    if not sent:
        return False
    parts = urlsplit(sent)
    host = request.headers.get("host", "")
    return parts.scheme == request.url.scheme and parts.netloc == host


async def read_form(request: Request, state: StateDep) -> FormData:
    """The POSTed form, after the size, Origin checks (403/413); CSRF is the caller's."""
    length = request.headers.get("content-length")
    if length is None or not length.isdigit() or int(length) > state.settings.ui_max_upload_bytes:
        raise TooLargeError(f"forms are limited to {state.settings.ui_max_upload_bytes} bytes")
    if not _same_origin(request):
        raise ForbiddenError("cross-origin form refused (Origin does not match)")
    return await request.form()


def _session_user(engine: Engine, session_id: str | None) -> Principal | None:
    with engine.connect() as conn:
        return lookup(conn=conn, session_id=session_id)


async def current_user(request: Request, state: StateDep) -> Principal:
    """The operator of the request's session cookie (read on a worker), or LoginRequiredError."""
    session_id = request.cookies.get(SESSION_COOKIE)
    user = None
    if session_id:
        user = await state.read(_session_user, engine=state.reader, session_id=session_id)
    if user is None:
        raise LoginRequiredError("log in with an operator token")
    return user


User = Annotated[Principal, Depends(current_user)]
SIGNED_IN = (Depends(current_user),)
"""The ``dependencies`` of a console route that needs a session but not its operator (a chart,
the rooms' CSV)."""


async def checked_form(request: Request, state: StateDep, user: User) -> AsyncIterator[FormData]:
    """A POSTed form from a logged-in operator: same origin, within size, its CSRF token."""
    form = await read_form(request, state)
    try:
        sent = form.get("csrf")
        if not csrf_ok(
            request.cookies.get(SESSION_COOKIE, ""), sent if isinstance(sent, str) else None
        ):
            raise ForbiddenError("missing or wrong CSRF token")
        yield form
    finally:
        await form.close()  # its uploaded files' temporary storage


CheckedForm = Annotated[FormData, Depends(checked_form)]


def _login_page(request: Request, error: str = "", status: int = 200) -> Response:
    pre = secrets.token_urlsafe(24)
    response = page(
        request, "login.html", {"login_csrf": csrf_token(pre), "error": error}, status=status
    )
    response.set_cookie(
        LOGIN_COOKIE,
        pre,
        max_age=600,
        path="/ui",
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )
    return response


@router.get("/login")
def login_form(request: Request) -> Response:
    """The login form."""
    return _login_page(request)


@router.post("/login")
async def login(request: Request, state: StateDep) -> Response:
    """Log in with an operator token: a session cookie, then the overview.

    Attempts are throttled by client address (a token bucket): past the burst, 429 with
    ``Retry-After`` and no look-up at all."""
    wait = state.logins.take(request.client.host if request.client else "?")
    if wait > 0:
        response = _login_page(request, "too many login attempts: wait a moment", status=429)
        response.headers["Retry-After"] = retry_after(wait)
        return response
    form = await read_form(request, state)
    unread: dict[str, str] = {}  # a field too long to be a token is no token: "" below
    sent = forms.text(form, "csrf", unread, limit=MAX_SECRET)
    if not csrf_ok(request.cookies.get(LOGIN_COOKIE, ""), sent or None):
        raise ForbiddenError("missing or wrong CSRF token")
    token = forms.text(form, "token", unread, limit=MAX_SECRET)
    try:
        with write_transaction(state.engine) as conn:
            sid, principal = create_session(
                conn=conn, token=token, ttl_s=state.settings.ui_session_s
            )
            record(conn=conn, principal=principal, action="login", target="console")
    except (UnauthorizedError, ForbiddenError) as exc:
        return _login_page(request, exc.detail, status=exc.status)
    response = RedirectResponse("/ui/", status_code=303)
    response.set_cookie(
        SESSION_COOKIE,
        sid,
        max_age=int(state.settings.ui_session_s),
        path="/ui",
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )
    response.delete_cookie(LOGIN_COOKIE, path="/ui", httponly=True, samesite="strict")
    return response


@router.post("/logout")
def logout(request: Request, state: StateDep, form: CheckedForm) -> Response:
    """End the session."""
    del form
    with write_transaction(state.engine) as conn:
        end_session(conn=conn, session_id=request.cookies.get(SESSION_COOKIE, ""))
    response = RedirectResponse("/ui/login", status_code=303)
    response.delete_cookie(SESSION_COOKIE, path="/ui", httponly=True, samesite="strict")
    return response
