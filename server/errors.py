"""Domain errors with a code and a status, and the one handler that renders them.

Every error a client sees has one shape, ``{"detail": "...", "code": "..."}``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException


class DomainError(Exception):
    """An error of the service, with a machine-readable code and an HTTP status."""

    status: ClassVar[int] = 400
    code: ClassVar[str] = "error"

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


class UnauthorizedError(DomainError):
    """No or an unknown bearer token."""

    status, code = 401, "unauthorized"


class ForbiddenError(DomainError):
    """The token may not do this."""

    status, code = 403, "forbidden"


class NotFoundError(DomainError):
    """No such room, machine, decision or token."""

    status, code = 404, "not_found"


class ConflictError(DomainError):
    """The request contradicts what is stored."""

    status, code = 409, "conflict"


class InvalidError(DomainError):
    """A request that is well-formed JSON but not acceptable."""

    status, code = 422, "invalid"


def _body(detail: str, code: str, status: int) -> JSONResponse:
    headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
    return JSONResponse({"detail": detail, "code": code}, status_code=status, headers=headers)


HtmlErrors = Callable[[Request, int, str, str], Response]
"""How the console renders an error of one of its pages: (request, status, code, detail)."""


def install_error_handlers(app: FastAPI, html: HtmlErrors | None = None) -> None:
    """Map domain errors, validation errors and HTTP errors to the one error shape.

    Under ``/ui`` (the console's pages), ``html`` renders them as a page instead.
    """

    def _out(request: Request, detail: str, code: str, status: int) -> Response:
        if html is not None and request.url.path.startswith("/ui"):
            return html(request, status, code, detail)
        return _body(detail, code, status)

    @app.exception_handler(DomainError)
    async def _domain(request: Request, exc: DomainError) -> Response:
        return _out(request, exc.detail, exc.code, exc.status)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> Response:
        parts = []
        for err in exc.errors()[:5]:
            loc = ".".join(str(p) for p in err.get("loc", ()) if p != "body")
            parts.append(f"{loc}: {err.get('msg', 'invalid')}" if loc else str(err.get("msg")))
        return _out(request, "; ".join(parts) or "invalid request", "invalid", 422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        code = {404: "not_found", 405: "method_not_allowed", 401: "unauthorized"}.get(
            exc.status_code, "http_error"
        )
        return _out(request, str(exc.detail), code, exc.status_code)

    @app.exception_handler(OperationalError)
    async def _unavailable(_: Request, exc: OperationalError) -> JSONResponse:
        # the database is down, restarting or locked: the client retries (a report is idempotent,
        # so a retry of one that did reach the database stores nothing twice); a broken
        # connection is dropped from the pool, and the next request opens a new one
        response = _body(
            f"the database is unavailable, retry: {type(exc.orig).__name__}", "unavailable", 503
        )
        response.headers["Retry-After"] = "1"
        return response
