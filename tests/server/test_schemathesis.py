"""No input a client can send gives a 5xx: schemathesis against the app's own OpenAPI, over HTTP."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from fleetrec.live import live_server
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.services.tokens import create_token
from tests.server.conftest import seed_database


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, str]]:
    d = tmp_path_factory.mktemp("st")
    url = f"sqlite:///{d / 'st.db'}"
    engine = create_db_engine(url)
    upgrade(engine)
    seed_database(engine)
    with engine.begin() as conn:
        token = create_token(conn=conn, role="operator")
        create_token(conn=conn, role="robot", room_names=["r1"])
    engine.dispose()
    with live_server(url, d / "server.log", FLEETREC_LIBRARY_TTL_S="0") as base:
        yield base, token


def check_operation(operation: Any, token: str) -> None:
    """Hypothesis cases of one operation, with and without the operator's token."""

    @given(case=operation.as_strategy())
    @settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck),
              database=None)  # fmt: skip
    def run(case: schemathesis.Case) -> None:
        for headers in ({"Authorization": f"Bearer {token}"}, {}):
            response = case.call(headers=headers)
            where = f"{case.method} {case.formatted_path}"
            assert response.status_code < 500, f"{where}: {response.text}"
            if response.status_code >= 400:
                assert set(response.json()) == {"detail", "code"}, f"{where}: {response.text}"

    run()


def test_no_input_gives_a_server_error(served: tuple[str, str]) -> None:
    base, token = served
    schema = schemathesis.openapi.from_url(f"{base}/openapi.json")
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 14
    # revoking tokens last: a case may revoke the operator's own token (id 1), after which
    # every other operation would only ever be answered 401
    operations.sort(key=lambda op: (op.method.upper(), op.path) == ("DELETE", "/tokens/{token_id}"))
    for operation in operations:
        check_operation(operation, token)
