"""Request bodies are standard JSON (RFC 8259) only.

Python's ``json`` reads ``NaN``, ``Infinity`` and ``-Infinity``, which are not JSON; a body with
one of them, one nested too deep to parse, or one that is not UTF-8 is refused like any other
undecodable body (422, ``invalid``). Routers take ``route_class=JSONRoute``. A body larger than
the limit (``FLEETREC_MAX_BODY_BYTES``) is refused with 413 (``too_large``).
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from formats import parse_json
from server.asgi import HttpMiddleware
from server.errors import error_response


class JSONRequest(Request):
    """A request whose ``json()`` reads standard JSON only."""

    async def json(self) -> Any:
        """The parsed body."""
        if not hasattr(self, "_json"):
            self._json = parse_json(await self.body())
        return self._json


class JSONRoute(APIRoute):
    """An API route whose bodies are parsed as standard JSON only."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        """FastAPI's handler, given a ``JSONRequest``."""
        handler = super().get_route_handler()

        async def strict(request: Request) -> Response:
            return await handler(JSONRequest(request.scope, request.receive))

        return strict


class BodyLimitMiddleware(HttpMiddleware):
    """Refuse a request body larger than ``max_bytes`` with 413 in the error shape.

    A declared ``Content-Length`` beyond it is refused before the body is read; a body sent
    without one is counted as it arrives (the route reading it gets the 413).
    """

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        super().__init__(app)
        self.max_bytes = max_bytes

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Refuse a declared oversize body at once; count an undeclared one as it arrives."""
        declared = Headers(scope=scope).get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            await self._too_large()(scope, receive, send)
            return
        seen = 0

        async def counted() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise HTTPException(413, self._detail())
            return message

        await self.app(scope, counted, send)

    def _detail(self) -> str:
        return f"the body is larger than {self.max_bytes} bytes"

    def _too_large(self) -> JSONResponse:
        return error_response(self._detail(), "too_large", 413, {"Connection": "close"})
