"""Domain errors with a code and a status, and the one handler that renders them.

Every error a client sees has one shape, ``{"detail": "...", "code": "..."}``: domain errors,
validation errors, HTTP errors (404, 405 with ``Allow``, 413), an unavailable database (503 with
``Retry-After``) and, from ``UnexpectedErrorMiddleware``, any unexpected exception (500, logged
with its traceback; the connection stays usable).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable
from typing import Any, ClassVar

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import Message, Receive, Scope, Send

from server.asgi import HttpMiddleware

log = logging.getLogger("fleetrec.server")

HTTP_CODES = {400: "bad_request", 401: "unauthorized", 404: "not_found",
              405: "method_not_allowed", 413: "too_large"}  # fmt: skip
"""Codes of the HTTP errors the framework raises."""


class DomainError(Exception):
    """An error of the service, with a machine-readable code and an HTTP status.

    A subclass names both in its header, as ``NotFoundError`` does.
    """

    status: ClassVar[int] = 400
    code: ClassVar[str] = "error"

    def __init_subclass__(cls, *, status: int, code: str, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.status, cls.code = status, code

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


class UnauthorizedError(DomainError, status=401, code="unauthorized"):
    """No or an unknown bearer token."""


class ForbiddenError(DomainError, status=403, code="forbidden"):
    """The token may not do this."""


class NotFoundError(DomainError, status=404, code="not_found"):
    """No such room, machine, decision or token."""


class ConflictError(DomainError, status=409, code="conflict"):
    """The request contradicts what is stored."""


class InvalidError(DomainError, status=422, code="invalid"):
    """A request that is well-formed JSON but not acceptable."""


class TooLargeError(DomainError, status=413, code="too_large"):
    """A part of a request beyond a limit of the server's (a room map's bytes or pixels, a
    console form)."""


class UnavailableError(DomainError, status=503, code="unavailable"):
    """The database cannot serve this now (busy, down or restarting): retry."""


def error_response(
    detail: str, code: str, status: int, headers: dict[str, str] | None = None
) -> JSONResponse:
    """The one error shape (a detail that quotes a lone surrogate is escaped, to stay UTF-8)."""
    headers = dict(headers or {})
    if status == 401:
        headers["WWW-Authenticate"] = "Bearer"
    if status == 503:
        headers.setdefault("Retry-After", "1")
    safe = detail.encode("utf-8", "backslashreplace").decode("utf-8")
    return JSONResponse({"detail": safe, "code": code}, status_code=status, headers=headers)


def _allowed(request: Request) -> str:
    """Every method the OpenAPI lists for the path (Starlette names only one route's)."""
    methods: set[str] = set()
    for template, operations in request.app.openapi().get("paths", {}).items():
        if re.fullmatch(re.sub(r"\{[^}/]+\}", "[^/]+", template), request.url.path):
            methods |= {m.upper() for m in operations}
    if "GET" in methods:
        methods.add("HEAD")
    return ", ".join(sorted(methods))


HtmlErrors = Callable[[Request, int, str, str], Response]
"""How the console renders an error of one of its pages: (request, status, code, detail)."""


def install_error_handlers(app: FastAPI, html: HtmlErrors | None = None) -> None:
    """Map domain errors, validation errors and HTTP errors to the one error shape.

    Under ``/ui`` (the console's pages), ``html`` renders them as a page instead.
    """

    def _out(
        request: Request, detail: str, code: str, status: int,
        headers: dict[str, str] | None = None,
    ) -> Response:  # fmt: skip
        if html is not None and request.url.path.startswith("/ui"):
            return html(request, status, code, detail)
        return error_response(detail, code, status, headers)

    @app.exception_handler(DomainError)
    async def _domain(request: Request, exc: DomainError) -> Response:
        return _out(request, exc.detail, exc.code, exc.status)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> Response:
        from server.schemas import UNION_TAGS  # a body's variant is not a place in the body

        parts = []
        for err in exc.errors()[:5]:
            where = [str(p) for p in err.get("loc", ()) if p != "body" and p not in UNION_TAGS]
            loc, msg = ".".join(where), str(err.get("msg", "invalid")).removeprefix("Value error, ")
            parts.append(f"{loc}: {msg}" if loc else msg)
        return _out(request, "; ".join(parts) or "invalid request", "invalid", 422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        headers = dict(exc.headers or {})
        if exc.status_code == 405:
            headers["Allow"] = _allowed(request) or headers.get("Allow", "")
        code = HTTP_CODES.get(exc.status_code, "http_error")
        return _out(request, str(exc.detail), code, exc.status_code, headers)

    @app.exception_handler(OperationalError)
    async def _unavailable(_: Request, exc: OperationalError) -> JSONResponse:
        # the database is down, restarting or locked: the client retries (a report is idempotent,
        # so a retry of one that did reach the database stores nothing twice); a broken
        # connection is dropped from the pool, and the next request opens a new one
        return error_response(
            f"the database is unavailable, retry: {type(exc.orig).__name__}", "unavailable", 503
        )

    @app.exception_handler(PoolTimeoutError)
    async def _busy(_: Request, exc: PoolTimeoutError) -> JSONResponse:
        return error_response("the database is busy, retry", "unavailable", 503)

    app.add_middleware(UnexpectedErrorMiddleware)


class UnexpectedErrorMiddleware(HttpMiddleware):
    """Any exception no handler took: logged with its traceback, answered 500 in the error shape.

    Unlike Starlette's outermost error middleware it does not re-raise once it has answered, so
    the server keeps the connection open for the client's next request.
    """

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Run the request; answer 500 for an exception raised before the response started."""
        started = False

        async def send_tracked(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, send_tracked)
        except Exception:
            if started:  # too late for an answer of our own
                raise
            log.exception("unexpected error in %s %s", scope.get("method"), scope.get("path"))
            response = error_response("internal server error", "internal", 500)
            await response(scope, receive, send)
