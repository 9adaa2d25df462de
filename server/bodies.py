"""Request bodies are standard JSON (RFC 8259) only.

Python's ``json`` reads ``NaN``, ``Infinity`` and ``-Infinity``, which are not JSON; a body with
one of them, one nested too deep to parse, or one that is not UTF-8 is refused like any other
undecodable body (422, ``invalid``). Routers take ``route_class=JSONRoute``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.routing import APIRoute


def _refuse_constant(name: str) -> Any:
    raise json.JSONDecodeError(f"{name} is not JSON", name, 0)


def parse_json(body: bytes) -> Any:
    """Standard JSON only: an error is a ``json.JSONDecodeError``."""
    try:
        return json.loads(body, parse_constant=_refuse_constant)
    except UnicodeDecodeError as exc:
        raise json.JSONDecodeError("not UTF-8", "", exc.start) from None
    except RecursionError:
        raise json.JSONDecodeError("nested too deep", "", 0) from None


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
