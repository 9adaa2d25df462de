"""The console's forms hold to the JSON API's rules on both engines: control characters and
over-long values refused at the field (422), a path no room can have a 404, an uploaded document
parsed within bounds; nothing stored by a refused form."""

from __future__ import annotations

import json
from typing import Any
from urllib.parse import quote

import httpx
import pytest
from sqlalchemy import func, select

from server.db.models import AuditEntry, Evaluation, Token
from tests.ui.console import ORIGIN, Console

CONTROL = ["a\x00b", "a\x1b[31mred", "bell\x07", "tab\there", "del\x7f", "c1\x85c1"]
GOOD = json.dumps(
    {"trials": 3, "rooms": 2, "strategies": {"neo": {"final_regret": 0.1, "curve": [0.3, 0.1]}}}
).encode()


def _counts(console: Console) -> tuple[int, int, int]:
    with console.engine.connect() as conn:
        return tuple(  # type: ignore[return-value]
            int(conn.execute(select(func.count()).select_from(t)).scalar_one())
            for t in (Token, Evaluation, AuditEntry)
        )


def _post(
    console: Console, path: str, data: dict[str, str], page: str, files: Any = None
) -> httpx.Response:
    """A form of the page at ``page`` posted to ``path``, with its CSRF token."""
    csrf = console.form(page)
    r: httpx.Response = console.client.post(
        path, data={**data, "csrf": csrf}, files=files, headers=ORIGIN, follow_redirects=False
    )
    return r


def _result(doc: bytes) -> dict[str, Any]:
    return {"result": ("r.json", doc, "application/json")}


@pytest.mark.parametrize("label", CONTROL)
@pytest.mark.parametrize("where", ["/ui/tokens", "/ui/strategies"])
def test_a_label_with_a_control_character_is_refused(
    console_any: Console, where: str, label: str
) -> None:
    console_any.logged_in()
    before = _counts(console_any)
    data: dict[str, str] = {"label": label}
    files: dict[str, Any] | None = _result(GOOD)
    if where == "/ui/tokens":
        data, files = {"role": "operator", "label": label}, None
    r = _post(console_any, where, data, where, files)
    assert r.status_code == 422
    assert "no control characters" in r.text
    assert _counts(console_any) == before


def test_over_long_fields_are_refused_at_the_field(console_any: Console) -> None:
    console_any.logged_in()
    before = _counts(console_any)
    for data in ({"role": "operator", "label": "x" * 129}, {"role": "r" * 5000, "label": "ok"},
                 {"role": "robot", "label": "ok", "rooms": "r1 " * 60_000}):  # fmt: skip
        assert _post(console_any, "/ui/tokens", data, "/ui/tokens").status_code == 422
    assert _counts(console_any) == before


@pytest.mark.parametrize("name", ["a\x00b", "a\x1bb", "x" * 200, "../r1"])
def test_a_room_path_no_room_can_have_is_a_404(console_any: Console, name: str) -> None:
    console_any.logged_in()
    before = _counts(console_any)
    path = f"/ui/rooms/{quote(name, safe='')}"
    assert console_any.client.get(path).status_code == 404
    data = {"strategy": "ucb", "confirm": "yes"}
    assert _post(console_any, f"{path}/strategy", data, "/ui/rooms/r1").status_code == 404
    assert _counts(console_any) == before


@pytest.mark.parametrize(
    ("doc", "problem"),
    [
        ("[" * 200_000 + "]" * 200_000, "nested too deep"),
        ('{"strategies": {"neo": {"final_regret": NaN, "curve": [0.1]}}}', "NaN is not JSON"),
        ('{"strategies": {"neo": {"final_regret": "nan", "curve": [0.1]}}}', "numbers"),
        ('{"strategies": {"neo": {"final_regret": 0.1, "curve": [true]}}}', "numbers"),
        ('{"strategies": {"neo": {"final_regret": 0.1, "curve": [0.1], "stderr": "x"}}}', "stderr"),
        ('{"strategies": {"n\\u0000eo": {"final_regret": 0.1, "curve": [0.1]}}}', "control"),
    ],
)
def test_an_uploaded_result_is_parsed_within_bounds(
    console_any: Console, doc: str, problem: str
) -> None:
    console_any.logged_in()
    before = _counts(console_any)
    upload = _result(doc.encode())
    r = _post(console_any, "/ui/strategies", {"label": "run"}, "/ui/strategies", upload)
    assert r.status_code == 422
    assert problem in r.text
    assert _counts(console_any) == before


def test_a_deep_machine_upload_is_refused_at_its_field(console_any: Console) -> None:
    console_any.logged_in()
    deep = "[" * 50_000 + "]" * 50_000  # under the form's size limit, past the parser's depth
    r = _post(console_any, "/ui/machines", {"name": "deep", "machine": deep}, "/ui/machines")
    assert r.status_code == 422
    assert "nested too deep" in r.text


def test_a_result_without_a_standard_error_is_stored_without_nan(console_any: Console) -> None:
    console_any.logged_in()
    r = _post(console_any, "/ui/strategies", {"label": "run"}, "/ui/strategies", _result(GOOD))
    assert r.status_code == 303
    with console_any.engine.connect() as conn:
        doc = conn.execute(select(Evaluation.doc)).scalar_one()
    assert "NaN" not in doc
    assert json.loads(doc)["strategies"]["neo"]["stderr"] is None
    assert console_any.client.get(r.headers["location"]).status_code == 200
