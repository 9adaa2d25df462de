"""The console's library pages: machine cards and uploads, the rating matrix, strategies."""

from __future__ import annotations

import json
import re
from pathlib import Path

from sqlalchemy import select, update

from server.db.models import Machine
from tests.ui.console import ORIGIN, Console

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
    console.trials("r1", 3)
    c = console.logged_in()
    r = c.get("/ui/machines")
    assert r.status_code == 200
    assert r.text.count('<div class="card" id="machine-') == 10
    assert r.text.count("/picture.png") == 1
    assert r.text.count("no picture of a run stored") == 9
    assert r.text.count("/diagram.png") == 10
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
            select(Machine.picture, Machine.in_library).where(Machine.name == "zigzag")
        ).one()
    assert stored == (PNG, False)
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
    chart = c.get("/ui/matrix.png")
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
    assert c.get(chart.group(1)).content.startswith(b"\x89PNG")
    bad = c.post(
        "/ui/strategies",
        data={"csrf": csrf, "label": "x"},
        headers=ORIGIN,
        files={"result": ("x.json", b'{"trials": 3}', "application/json")},
    )
    assert bad.status_code == 422
    assert 'id="result-error">strategies: missing' in bad.text
