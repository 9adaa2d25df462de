"""The console's library pages: machine cards and uploads, the rating matrix, strategies."""

from __future__ import annotations

import json
import re
import threading
import time
from pathlib import Path
from typing import Any
from unittest.mock import patch

from sqlalchemy import insert, select, update

from server.db.models import Machine
from server.ui import charts, pages_library
from server.ui.diagrams import draw_missing_diagrams, drawer
from server.ui.pages_library import PAGE_SIZE
from tests.ui.console import ORIGIN, Console, drawn

REPO = Path(__file__).resolve().parents[2]
GOOD = {
    "states": [
        {"name": "go", "instruction": {"kind": "drive", "v": 1, "w": 0}},
        {"name": "turn", "instruction": {"kind": "spiral", "v0": 1.8}},
    ],
    "initial": "go",
    "timers": [{"name": "t0", "seconds": 2}],
    "transitions": [
        {"from": "go", "on": "collision", "to": ["turn"]},
        {"from": "turn", "on": "t0", "to": ["go", "turn"]},
    ],
}
PNG = b"\x89PNG\r\n\x1a\n" + b"\0" * 32


def test_machines_show_a_card_per_library_machine(console: Console) -> None:
    with console.engine.begin() as conn:
        conn.execute(update(Machine).where(Machine.id == 1).values(picture=PNG))
    draw_missing_diagrams(console.engine, library_only=True)  # what the build does
    console.trials("r1", 3)
    c = console.logged_in()
    r = c.get("/ui/machines")
    assert r.status_code == 200
    assert r.text.count('<div class="card" id="machine-') == 10
    assert r.text.count("/picture.png") == 1
    assert r.text.count("no picture of a run stored") == 9
    assert r.text.count("/diagram.png") == 10
    # every image is lazy, with its size (the layout does not jump as they come)
    for img in re.findall(r"<img [^>]*>", r.text):
        assert 'loading="lazy"' in img, img
        assert re.search(r'width="\d+" height="\d+"', img), img
    chosen = sum(int(n) for n in re.findall(r"chosen (\d+) times", r.text))
    assert chosen == 3
    pic = c.get("/ui/machines/1/picture.png")
    assert (pic.status_code, pic.content) == (200, PNG)
    assert c.get("/ui/machines/2/picture.png").status_code == 404
    diagram = c.get("/ui/machines/2/diagram.png")
    assert diagram.status_code == 200
    assert diagram.content.startswith(b"\x89PNG")
    tag = diagram.headers["etag"]
    assert c.get("/ui/machines/2/diagram.png", headers={"If-None-Match": tag}).status_code == 304
    one = c.get("/ui/machines/2")
    assert one.status_code == 200
    assert "&#34;format&#34;: &#34;fleetrec.machine/1&#34;" in one.text


def test_a_diagram_not_stored_is_never_drawn_on_the_request(console: Console) -> None:
    """A machine without a stored diagram: its card says so, its diagram is a quick 404, and a
    background drawer stores it (one at a time), after which it is served."""
    c = console.logged_in()
    release = threading.Event()

    def held_diagram(machine_id: int, name: str, doc: str) -> bytes:
        """A drawing that waits for the test: a request that drew would wait with it."""
        del name, doc
        release.wait(30)
        return b"\x89PNG drawn %d" % machine_id

    with patch("server.ui.diagrams.machine_diagram", side_effect=held_diagram):
        r = c.get("/ui/machines/3/diagram.png")  # answered while every drawing is held
        assert r.status_code == 404
        assert "is being drawn" in r.text
        listed = c.get("/ui/machines")
        assert listed.text.count("state diagram being drawn") == 10
        assert "/diagram.png" not in listed.text
        assert not release.is_set()
        release.set()
        app_engine = c.app.state.fleetrec.engine  # type: ignore[attr-defined]
        assert drawer(app_engine).idle(timeout_s=30)
    with console.engine.connect() as conn:
        drawn = conn.execute(select(Machine.id).where(Machine.diagram.is_not(None))).scalars()
        assert sorted(drawn) == list(range(1, 11))
    assert c.get("/ui/machines/3/diagram.png").content == b"\x89PNG drawn 3"
    assert c.get("/ui/machines").text.count("/diagram.png") == 10


def test_the_machines_list_is_paginated(console: Console) -> None:
    with console.engine.begin() as conn:
        conn.execute(insert(Machine), [
            {"name": f"old-{i}", "doc": "{}", "sha256": "0" * 64, "in_library": False,
             "diagram": PNG}
            for i in range(PAGE_SIZE * 2 + 5)
        ])  # fmt: skip
    c = console.logged_in()
    first = c.get("/ui/machines?show=other")
    assert first.status_code == 200
    assert first.text.count('<div class="card" id="machine-') == PAGE_SIZE
    assert "page 1 of 3" in first.text
    assert 'rel="next" href="/ui/machines?show=other&amp;page=2"' in first.text
    assert 'rel="prev"' not in first.text
    last = c.get("/ui/machines?show=other&page=3")
    assert last.text.count('<div class="card" id="machine-') == 5
    assert 'rel="prev" href="/ui/machines?show=other&amp;page=2"' in last.text
    assert 'rel="next"' not in last.text
    assert "old-52" in last.text
    assert "old-0<" not in last.text
    library = c.get("/ui/machines")  # the library's own list: 10 machines, one page
    assert library.text.count('<div class="card" id="machine-') == 10
    assert "page 1 of 1" in library.text
    beyond = c.get("/ui/machines?show=other&page=4")
    assert beyond.status_code == 404
    assert "no page 4 of other machines: there are 3" in beyond.text
    for bad in ("page=0", "page=x", "show=all", f"page={10**12}"):
        assert c.get(f"/ui/machines?{bad}").status_code == 422, bad


def test_an_unknown_machine_is_a_404_page(console: Console) -> None:
    c = console.logged_in()
    for path in ("/ui/machines/999", "/ui/machines/999/diagram.png"):
        r = c.get(path)
        assert r.status_code == 404
        assert "no machine 999" in r.text


def test_a_machine_upload_is_stored_with_its_picture(console: Console) -> None:
    c = console.logged_in()
    csrf = console.form("/ui/machines")
    r = c.post(
        "/ui/machines",
        headers=ORIGIN,
        follow_redirects=False,
        data={"csrf": csrf, "name": "zigzag", "machine": json.dumps(GOOD)},
        files={"picture": ("run.png", PNG, "image/png")},
    )
    assert r.status_code == 303
    page = c.get(r.headers["location"])
    assert page.status_code == 200
    assert "zigzag" in page.text
    with console.engine.connect() as conn:
        stored = conn.execute(
            select(Machine.picture, Machine.in_library, Machine.diagram).where(
                Machine.name == "zigzag"
            )
        ).one()
    assert stored[:2] == (PNG, False)
    assert stored.diagram.startswith(b"\x89PNG")  # drawn once, at the upload
    assert "/diagram.png" in page.text
    listed = c.get("/machines?library=false", headers=console.op).json()
    assert [m["name"] for m in listed] == ["zigzag"]


def test_a_bad_machine_upload_shows_its_error_at_the_field(console: Console) -> None:
    c = console.logged_in()
    csrf = console.form("/ui/machines")
    bad_target = {**GOOD, "transitions": [{"from": "go", "on": "collision", "to": ["dock"]}]}
    cases = [
        ({"name": "m1", "machine": "{not json"}, "machine", "not JSON"),
        (
            {"name": "m1", "machine": json.dumps(bad_target)},
            "machine",
            "transitions[0].to[0]: unknown state &#39;dock&#39;",
        ),
        ({"name": "bad name!", "machine": json.dumps(GOOD)}, "name", "letters, digits"),
        ({"name": "lib-000", "machine": json.dumps(GOOD)}, "name", "already called"),
    ]
    for data, field, says in cases:
        r = c.post("/ui/machines", data={"csrf": csrf, **data}, headers=ORIGIN)
        assert r.status_code == 422, data
        error = re.search(rf'<div class="field-error" id="{field}-error">([^<]+)</div>', r.text)
        assert error is not None, (field, r.text[-2000:])
        assert says in error.group(1)
        assert 'aria-invalid="true"' in r.text
    not_png = c.post(
        "/ui/machines",
        headers=ORIGIN,
        data={"csrf": csrf, "name": "m2", "machine": json.dumps(GOOD)},
        files={"picture": ("run.png", b"GIF89a", "image/png")},
    )
    assert not_png.status_code == 422
    assert 'id="picture-error">not a PNG image<' in not_png.text
    assert c.get("/machines?library=false", headers=console.op).json() == []


def test_an_oversized_upload_is_refused_with_413(console: Console) -> None:
    c = console.logged_in()
    csrf = console.form("/ui/machines")
    huge = "x" * (2 * 1024 * 1024)
    r = c.post("/ui/machines", data={"csrf": csrf, "name": "big", "machine": huge}, headers=ORIGIN)
    assert r.status_code == 413
    assert c.get("/machines?library=false", headers=console.op).json() == []


def test_the_matrix_is_a_heatmap_whose_cells_open_their_ratings(console: Console) -> None:
    console.trials("r1", 2, coverage=0.3)
    c = console.logged_in()
    r = c.get("/ui/matrix")
    assert r.status_code == 200
    assert "ismap" in r.text
    chart = drawn(c, "/ui/matrix.png")
    assert chart.status_code == 200
    assert chart.content.startswith(b"\x89PNG")
    from io import BytesIO

    from PIL import Image

    assert Image.open(BytesIO(chart.content)).size == (900, 600)
    assert (
        c.get("/ui/matrix.png", headers={"If-None-Match": chart.headers["etag"]}).status_code == 304
    )
    top_left = c.get("/ui/matrix/cell?75,52")  # the first cell: train-0000 x machine 1
    assert top_left.status_code == 200
    assert "train-0000" in top_left.text
    assert "machine 1<" in top_left.text
    assert 'id="rating"' in top_left.text
    bottom = c.get("/ui/matrix/cell?75,549")  # the last row: the fleet room r1
    assert bottom.status_code == 200
    assert ">r1</a>" in bottom.text
    outside = c.get("/ui/matrix/cell?2,2", follow_redirects=False)
    assert outside.status_code == 303
    by_id = c.get("/ui/matrix/cell?room=1&machine=2")
    assert by_id.status_code == 200
    assert "train-0000" in by_id.text
    assert c.get("/ui/matrix/cell?room=9999&machine=2").status_code == 404


def test_strategies_show_an_uploaded_evaluation(console: Console) -> None:
    c = console.logged_in()
    empty = c.get("/ui/strategies")
    assert empty.status_code == 200
    assert "No result yet" in empty.text
    csrf = csrf_page = console.form("/ui/strategies")
    del csrf_page
    result = (REPO / "docs" / "results" / "demo" / "demo.json").read_bytes()
    r = c.post(
        "/ui/strategies",
        data={"csrf": csrf, "label": "demo"},
        headers=ORIGIN,
        files={"result": ("demo.json", result, "application/json")},
        follow_redirects=False,
    )
    assert r.status_code == 303
    shown = c.get(r.headers["location"])
    names = re.findall(r"<tr><td>([a-z]+)</td><td class=\"num\">", shown.text)
    assert names == ["neo", "recommender", "ucb", "random"]  # lowest final regret first
    chart = re.search(r'src="(/ui/strategies/\d+/regret.png)"', shown.text)
    assert chart is not None
    assert drawn(c, chart.group(1)).content.startswith(b"\x89PNG")
    bad = c.post(
        "/ui/strategies",
        data={"csrf": csrf, "label": "x"},
        headers=ORIGIN,
        files={"result": ("x.json", b'{"trials": 3}', "application/json")},
    )
    assert bad.status_code == 422
    assert 'id="result-error">strategies: missing' in bad.text


def test_a_chart_slow_to_draw_is_a_placeholder_until_it_is_drawn(console: Console) -> None:
    """A request waits ``WAIT_S`` at most for its chart; the drawing goes on, once, and the next
    request gets it."""
    c = console.logged_in()
    real = charts.heatmap_chart
    calls: list[int] = []

    release = threading.Event()

    def held(*args: Any) -> bytes:
        """A drawing that waits for the test: a request that waited for it would fail below."""
        calls.append(1)
        release.wait(30)
        return real(*args)

    with patch.object(charts, "WAIT_S", 0.05), patch.object(pages_library, "heatmap_chart", held):
        first = c.get("/ui/matrix.png")
        assert first.status_code == 200
        assert first.headers["content-type"] == "image/svg+xml"
        assert first.headers["cache-control"] == "no-store"
        assert c.get("/ui/matrix.png").headers["content-type"] == "image/svg+xml"  # still drawing
        release.set()
        deadline = time.monotonic() + 30.0  # the drawing goes on: ask again until it is done
        while (drawn := c.get("/ui/matrix.png")).headers["content-type"] != "image/png":
            assert time.monotonic() < deadline, "the chart was never drawn"
            time.sleep(0.1)
    assert drawn.headers["content-type"] == "image/png"
    assert drawn.content.startswith(b"\x89PNG")
    assert calls == [1]  # drawn once, however many asked
