"""The robots' endpoints under arbitrary JSON: a documented 4xx or a success, never a 5xx.

Every JSON type, NaN and infinities (sent as Python writes them, which is not JSON), huge and
tiny numbers, control characters and lone surrogates, deep nesting; and, after every refusal,
the database unchanged.
"""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sqlalchemy import func, select

from server.db.models import Decision, Room, Token, TokenRoom, Trial
from tests.server.world import World

pytestmark = pytest.mark.slow  # hypothesis over the robots' endpoints: outside the quick tier

REFUSALS = {401, 403, 404, 409, 413, 422}
"""What the OpenAPI documents for these operations (and 503 only if the database is down)."""

scalars = (
    st.none() | st.booleans() | st.integers() | st.integers(min_value=-(2**80), max_value=2**80)
    | st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, -0.0, 5e-324,
    1e-200, 1e308, 1.0, 0.5, 2**31 - 1, 2**31, 2**63]) | st.text(max_size=20)
    | st.sampled_from(["r1", "r2", "\x00", "a\x00b", "\x85", "\ud800", "", "x" * 200, "1", "0.5"])
)  # fmt: skip
json_values = st.recursive(
    scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
        st.sampled_from(["room_id", "decision_id", "coverage", "machine_id", "report_id"])
        | st.text(max_size=8), inner, max_size=5),
    max_leaves=12,
)  # fmt: skip
fields = st.fixed_dictionaries(
    {}, optional={"room_id": json_values, "decision_id": json_values, "coverage": json_values,
                  "machine_id": json_values, "report_id": json_values},
)  # fmt: skip
bodies = fields | json_values | st.integers(1, 3000).map(lambda n: "[" * n + "]" * n)


def encode(body: Any) -> bytes:
    if isinstance(body, str) and body.startswith("["):
        return body.encode()  # deep nesting, as text
    return json.dumps(body, allow_nan=True).encode("utf-8", "surrogatepass")


def snapshot(w: World) -> tuple[int, ...]:
    with w.engine.connect() as conn:
        return tuple(
            int(conn.execute(select(func.count()).select_from(t)).scalar_one())
            for t in (Room, Decision, Trial, Token, TokenRoom)
        )


def test_robots_endpoints_take_any_json(world: World) -> None:
    w = world
    decision = w.client.post("/recommend", json={"room_id": "r1"}, headers=w.bot).json()

    @given(path=st.sampled_from(["/recommend", "/report"]), body=bodies,
           who=st.sampled_from(["bot", "op"]), known=st.booleans())  # fmt: skip
    @settings(max_examples=150, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    def run(path: str, body: Any, who: str, known: bool) -> None:
        if known and isinstance(body, dict) and path == "/report":
            body = {**body, "decision_id": decision["decision_id"]}
        before = snapshot(w)
        r = w.client.post(path, content=encode(body), headers={
            **getattr(w, who), "content-type": "application/json"})  # fmt: skip
        assert r.status_code < 500, (path, body, r.text)
        assert r.status_code in REFUSALS or 200 <= r.status_code < 300, (path, body, r.text)
        if r.status_code >= 400:
            assert set(r.json()) == {"detail", "code"}, r.text
            assert snapshot(w) == before, (path, body, r.text)
        json.loads(r.content)  # standard JSON, always

    run()
