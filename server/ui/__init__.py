"""The operators' console: server-rendered pages under ``/ui``, served by the fleet app.

Jinja2 templates and one vendored script (htmx) with no build step; charts are drawn on the
server with matplotlib's object API. ``install_ui(app)`` mounts it all.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.types import Message, Receive, Scope, Send

from server.asgi import HttpMiddleware
from server.deps import AppState
from server.ui import auth, pages_admin, pages_fleet, pages_library
from server.ui.charts import stop_charts
from server.ui.diagrams import draw_missing_diagrams, stop_drawer
from server.ui.pages_library import start_reckoning, stop_reckoning
from server.ui.render import HERE, page

__all__ = [
    "draw_missing_diagrams",
    "html_error",
    "install_console_redirect",
    "install_ui",
    "start_reckoning",
    "stop_drawer",
    "stop_slow_work",
]

CSP = "default-src 'self'; frame-ancestors 'none'; form-action 'self'; base-uri 'none'"


class ConsoleHeaders(HttpMiddleware):
    """Security headers on every response under ``/ui`` (a plain ASGI middleware)."""

    def handles(self, scope: Scope) -> bool:
        """Requests under ``/ui`` only."""
        return super().handles(scope) and str(scope.get("path", "")).startswith("/ui")

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Add the headers to the response's start."""

        async def send_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                names = {k.lower() for k, _ in headers}
                headers += [
                    (b"content-security-policy", CSP.encode()),
                    (b"x-content-type-options", b"nosniff"),
                    (b"referrer-policy", b"same-origin"),
                    (b"x-frame-options", b"DENY"),
                ]
                if b"cache-control" not in names:
                    headers.append((b"cache-control", b"no-store"))
                message["headers"] = headers
            await send(message)

        await self.app(scope, receive, send_headers)


def html_error(request: Request, status: int, code: str, detail: str) -> Response:
    """A console error as a page; without a session, the login form instead."""
    if code == "login_required":
        if request.headers.get("hx-request"):
            return Response(status_code=401, headers={"HX-Redirect": "/ui/login"})
        return RedirectResponse("/ui/login", status_code=303)
    return page(
        request, "error.html", {"status": status, "code": code, "detail": detail}, status=status
    )


def install_ui(app: FastAPI) -> None:
    """Mount the console on ``app`` (its error pages come from ``html_error``)."""
    app.add_middleware(ConsoleHeaders)
    app.mount("/ui/static", StaticFiles(directory=HERE / "static"), name="ui-static")
    for module in (auth, pages_fleet, pages_library, pages_admin):
        app.include_router(module.router)


def install_console_redirect(app: FastAPI, port: int) -> None:
    """The console served on ``port`` by a worker of its own: every ``/ui`` request here is
    redirected there (307: the method and body kept), on the host the client asked for."""

    async def to_console(request: Request) -> Response:
        url = request.url.replace(port=port)
        return RedirectResponse(str(url), status_code=307)

    app.add_route("/ui", to_console, methods=["GET", "HEAD", "POST"], include_in_schema=False)
    app.add_route(
        "/ui/{path:path}", to_console, methods=["GET", "HEAD", "POST"], include_in_schema=False
    )


def stop_slow_work(state: AppState, timeout_s: float = 30.0) -> None:
    """At the app's shutdown, before its engines are disposed: wait for its charts being drawn
    and its fleet regret being reckoned, which read its database."""
    stop_charts(state, timeout_s)
    stop_reckoning(state, timeout_s)
