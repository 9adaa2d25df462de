"""The served OpenAPI says what the server really accepts and answers.

FastAPI's document is completed here: every error an operation can give is listed with the one
error shape (FastAPI's own 422 schema is not what the server sends), a 503 with its
``Retry-After`` header, 400 and 413 where there is a body, and the machine document of
``POST /machines`` is the format's JSON Schema (``formats.machine.json_schema()``), not an object.
What a JSON Schema cannot say (that the states and events a machine names exist) is said in its
description.
"""

from __future__ import annotations

import json
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from formats import ErrorBody, json_schema

ERROR = {"model": ErrorBody}
AUTH_ERRORS: dict[int | str, dict[str, Any]] = {
    401: {**ERROR, "description": "no or an unknown bearer token"},
    403: {**ERROR, "description": "the token may not do this"},
}
SERVICE_ERRORS: dict[int | str, dict[str, Any]] = {
    503: {**ERROR, "description": "the database is busy or unavailable: retry after Retry-After"}
}
_REF = "#/components/schemas/ErrorBody"
_DESCRIPTIONS = {
    "400": "the body could not be read",
    "401": "no or an unknown bearer token",
    "403": "the token may not do this",
    "413": "the body is larger than the server's limit (FLEETREC_MAX_BODY_BYTES)",
    "422": "the request is not valid",
    "503": "the database is busy or unavailable: retry after Retry-After",
}
_RETRY_AFTER = {"Retry-After": {"description": "seconds to wait", "schema": {"type": "string"}}}
MACHINE_NOTE = (
    "A `fleetrec.machine/1` document. Beyond this schema, names must be unique, `initial`, "
    "every transition's `from` and `to` must name states of the machine, and `on` must be "
    "`collision`, `bump<N>` or a timer of the machine (422 otherwise, naming the field)."
)


def _error(status: str) -> dict[str, Any]:
    out: dict[str, Any] = {
        "description": _DESCRIPTIONS.get(status, "error"),
        "content": {"application/json": {"schema": {"$ref": _REF}}},
    }
    if status == "503":
        out["headers"] = _RETRY_AFTER
    return out


def _machine_schemas() -> tuple[dict[str, Any], dict[str, Any]]:
    """The machine document and its definitions, with references into the components."""
    text = json.dumps(json_schema()).replace('"#/$defs/', '"#/components/schemas/Machine')
    schema = json.loads(text)
    defs = {f"Machine{k}": v for k, v in schema.pop("$defs").items()}
    for key in ("$schema", "$id"):
        schema.pop(key, None)
    schema["description"] = MACHINE_NOTE
    return schema, defs


def complete(doc: dict[str, Any]) -> dict[str, Any]:
    """Add the error responses, and the machine document's schema, to FastAPI's document."""
    schemas = doc.setdefault("components", {}).setdefault("schemas", {})
    machine, defs = _machine_schemas()
    schemas.update(defs)
    schemas["MachineDocument"] = machine
    create = schemas.get("MachineCreate")
    if create is not None:
        create["properties"]["machine"] = {"$ref": "#/components/schemas/MachineDocument"}
    get_doc = doc.get("paths", {}).get("/machines/{machine_id}", {}).get("get")
    if get_doc is not None:
        get_doc["responses"]["200"] = {
            "description": "the machine document",
            "content": {
                "application/json": {"schema": {"$ref": "#/components/schemas/MachineDocument"}}
            },
        }
    for name in ("HTTPValidationError", "ValidationError"):
        schemas.pop(name, None)
    for path in doc.get("paths", {}).values():
        for op in path.values():
            responses = op.setdefault("responses", {})
            statuses = ["503"]
            if op.get("security"):
                statuses += ["401", "403"]
            if op.get("parameters") or op.get("requestBody"):
                statuses.append("422")
            if op.get("requestBody"):
                statuses += ["400", "413"]
            for status in statuses:
                responses[status] = _error(status)
    return doc


def install_openapi(app: FastAPI) -> None:
    """Serve the completed document."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            doc = get_openapi(
                title=app.title, version=app.version, routes=app.routes, description=app.description
            )
            app.openapi_schema = complete(doc)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
