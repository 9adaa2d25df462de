"""Schemathesis hooks: what the OpenAPI cannot say about a machine document, for positive cases.

A JSON Schema cannot say that the states a machine's transitions name exist; schemathesis'
valid-by-schema machines nearly always name states that do not, and the server rightly refuses
them (422). For positive cases only, this hook makes the generated document's references point
at its own states and events, so that "valid data is accepted" is tested on real uploads.
Negative cases are left as generated. A ``DELETE /tokens/{token_id}`` of the operator's own
token (id 1, made first) revokes the robot's (id 2) instead: otherwise every later case would
be answered 401. A JSON Schema cannot say either that a string is a floor plan: the map of a
positive ``POST /rooms`` case is replaced by a real one (a walled 2 m by 2.5 m room, PNG). Load
with ``SCHEMATHESIS_HOOKS=tests.server.st_hooks``.
"""

from __future__ import annotations

import base64
import contextlib
import io
import re
from typing import Any

import numpy as np
import schemathesis
from PIL import Image

BUMP = re.compile(r"^bump(0|[1-9][0-9]*)$")


def _room_map() -> dict[str, Any]:
    free = np.zeros((80, 100), dtype=bool)
    free[2:-2, 2:-2] = True
    buf = io.BytesIO()
    Image.fromarray(free).save(buf, format="PNG")
    return {"image": base64.b64encode(buf.getvalue()).decode(), "resolution_m": 0.0254}


ROOM_MAP = _room_map()
"""A map the server accepts."""


def repair(doc: dict[str, Any]) -> dict[str, Any]:
    """The document with unique names and references to its own states and events."""
    states = list({s["name"]: s for s in doc["states"]}.values())
    names = [s["name"] for s in states]
    timers = [t for t in {t["name"]: t for t in doc.get("timers", [])}.values()
              if t["name"] != "collision" and not BUMP.match(t["name"])]  # fmt: skip
    events = ["collision", *(t["name"] for t in timers)]
    transitions = []
    for i, tr in enumerate(doc.get("transitions", [])):
        ok_event = tr["on"] in events or BUMP.match(tr["on"])
        transitions.append({
            "from": tr["from"] if tr["from"] in names else names[i % len(names)],
            "on": tr["on"] if ok_event else events[i % len(events)],
            "to": [t if t in names else names[j % len(names)] for j, t in enumerate(tr["to"])],
        })  # fmt: skip
    out = {**doc, "states": states, "initial": doc["initial"] if doc["initial"] in names
           else names[0], "transitions": transitions}  # fmt: skip
    if "timers" in doc:
        out["timers"] = timers
    return out


@schemathesis.hook
def map_case(context: Any, case: Any) -> Any:
    """Repair the machine of a positive ``POST /machines`` case, the map of a ``POST /rooms``."""
    meta = case.meta
    positive = meta is not None and meta.generation.mode.is_positive
    body = case.body
    op = (case.operation.method.upper(), case.operation.path)
    if op == ("DELETE", "/tokens/{token_id}") and (case.path_parameters or {}).get("token_id") == 1:
        case.path_parameters = {**case.path_parameters, "token_id": 2}
    if positive and op == ("POST", "/rooms") and isinstance(body, dict) and body.get("map"):
        case.body = {**body, "map": ROOM_MAP}
    if (positive and case.operation.method.upper() == "POST" and case.operation.path == "/machines"
            and isinstance(body, dict) and isinstance(body.get("machine"), dict)):  # fmt: skip
        with contextlib.suppress(KeyError, TypeError, IndexError):
            case.body = {**body, "machine": repair(body["machine"])}
    return case
