"""The base of the server's plain ASGI middlewares: they see HTTP requests, any other scope passes.

Plain ASGI rather than Starlette's ``BaseHTTPMiddleware``: a subclass wraps ``receive`` and
``send`` and streams the body through untouched.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Receive, Scope, Send


class HttpMiddleware:
    """A middleware of the HTTP requests it ``handles``; the lifespan and any request it leaves
    alone go to the app untouched."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    def handles(self, scope: Scope) -> bool:
        """Whether ``http`` takes this scope: every HTTP request."""
        return bool(scope["type"] == "http")

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if self.handles(scope):
            await self.http(scope, receive, send)
        else:
            await self.app(scope, receive, send)

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        """The middleware's work on a request it handles (it calls ``self.app`` itself)."""
        raise NotImplementedError
