"""The console's forms under arbitrary values, like the API's bodies: every field of every form
gets text with control characters, lone surrogates, NUL, huge and empty values and near-valid
ones, on both engines. Never a 5xx; and no control character ever reaches the database."""

from __future__ import annotations

import json
import re
from typing import Any
from urllib.parse import quote

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sqlalchemy import Engine, inspect, select, text

from simulator.randmachine import random_machines
from tests.ui.console import ORIGIN, Console

pytestmark = pytest.mark.slow  # hypothesis over the console's forms: outside the quick tier

CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")
controls = st.sampled_from(["\x00", "a\x00b", "\x1b[31m", "\x07", "x\x85y", "\tx", "\x7f", "\x9b"])
values = controls | st.text(max_size=40) | st.sampled_from([
    "", "x" * 5000, "r1", "r1, r2", "ucb", "neo", "robot", "operator", "yes", "0.5", "-1", "nan",
    "1e400", "-0.0", "\u202e", "é",
])  # fmt: skip
"""What a field is sent: control characters, anything, and values near the valid ones."""
documents = st.sampled_from([
    "[" * 50_000 + "]" * 50_000, '{"strategies": {"neo": {"final_regret": NaN, "curve": []}}}',
    '{"strategies": {"n\\u0000": {"final_regret": 0.1, "curve": [0.1]}}}',
    json.dumps({"strategies": {"neo": {"final_regret": 0.1, "curve": [0.2, 0.1]}}}),
    json.dumps({"states": [{"name": "a\u0000", "instruction": {"kind": "drive", "v": 1}}]}),
])  # fmt: skip


def form(**valid: str | st.SearchStrategy[str]) -> st.SearchStrategy[dict[str, str]]:
    """The form's fields, each either a valid value (so that the others reach the database) or
    any value at all."""
    fields = {k: v if isinstance(v, st.SearchStrategy) else st.just(v) for k, v in valid.items()}
    return st.fixed_dictionaries({k: v | values for k, v in fields.items()})


MACHINE = random_machines(1, seed=1)[0].to_json()
RESULT = json.dumps({"strategies": {"neo": {"final_regret": 0.1, "curve": [0.2, 0.1]}}})
FORMS: list[tuple[str, str, st.SearchStrategy[str], st.SearchStrategy[Any]]] = [
    ("/ui/tokens", "/ui/tokens", st.just(""), form(
        role=st.sampled_from(["operator", "robot"]), label="vac-1",
        rooms=st.sampled_from(["", "r1 r2"]))),
    ("/ui/rooms/{path}/strategy", "/ui/rooms/r1", st.just("r1"), form(
        strategy="ucb", c="0.5", noise_floor="0.01", confirm="yes")),
    ("/ui/machines", "/ui/machines", st.just(""), form(
        name="m-1", machine=st.just(MACHINE) | documents)),
    ("/ui/strategies", "/ui/strategies", st.just(""), form(
        label="run", result=st.just(RESULT) | documents)),
    ("/ui/tokens/{path}/revoke", "/ui/tokens", st.just("2"), form()),
]  # fmt: skip
"""(path, the page whose form it is, the path's part, the fields) of every form a logged-in
operator posts."""


def _stored_text(engine: Engine) -> list[str]:
    """Every text value in every table the console writes (a small database: all of it)."""
    out: list[str] = []
    tables = ("tokens", "rooms", "machines", "evaluations", "audit", "ui_sessions")
    with engine.connect() as conn:
        for table in tables:
            columns = [c["name"] for c in inspect(engine).get_columns(table)]
            for row in conn.execute(text(f"SELECT {', '.join(columns)} FROM {table}")):
                out += [v for v in row if isinstance(v, str)]
    return out


@pytest.mark.parametrize(("path", "page", "part", "fields"), FORMS, ids=[f[0] for f in FORMS])
def test_a_form_takes_any_value_without_a_5xx_or_a_control_character_stored(
    console_any: Console, path: str, page: str, part: st.SearchStrategy[str],
    fields: st.SearchStrategy[dict[str, str]],
) -> None:  # fmt: skip
    c = console_any
    c.logged_in()
    csrf = c.form(page)

    @settings(max_examples=80, deadline=None, suppress_health_check=list(HealthCheck))
    @given(data=fields, where=part | values)
    def post(data: dict[str, str], where: str) -> None:
        target = path.format(path=quote(where, safe="") or "x")
        sent = {k: v for k, v in data.items() if k != "result"}
        files = None
        if "result" in data:
            files = {"result": ("r.json", data["result"].encode("utf-8", "surrogatepass"))}
        sent = {
            k: v.encode("utf-8", "surrogatepass").decode("utf-8", "replace")
            for k, v in sent.items()
        }
        r = c.client.post(target, data={**sent, "csrf": csrf}, files=files, headers=ORIGIN,
                          follow_redirects=False)  # fmt: skip
        assert r.status_code < 500, (target, data, r.text[:300])

    post()
    bad = [v for v in _stored_text(c.engine) if CONTROL.search(v)]
    assert bad == []


def test_the_login_form_takes_any_token(console_any: Console) -> None:
    c = console_any

    @settings(max_examples=80, deadline=None, suppress_health_check=list(HealthCheck))
    @given(token=values)
    def login(token: str) -> None:
        page = c.client.get("/ui/login")
        csrf = re.search(r'name="csrf" value="([^"]+)"', page.text)
        assert csrf is not None
        r = c.client.post("/ui/login", data={"csrf": csrf.group(1), "token": token},
                          headers=ORIGIN, follow_redirects=False)  # fmt: skip
        assert r.status_code in (303, 401, 403, 429), (token, r.status_code, r.text[:300])

    login()
    with c.engine.connect() as conn:
        assert conn.execute(select(text("count(*)")).select_from(text("ui_sessions"))).scalar() == 0
