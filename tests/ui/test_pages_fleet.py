"""The console's fleet pages over TestClient: overview, rooms (sort, filter, page, CSV), a room."""

from __future__ import annotations

import csv
import io

import pytest

from tests.ui.built import app_engines, statements
from tests.ui.console import ORIGIN, Console, drawn


def test_overview_shows_the_fleet_and_refreshes_itself(console: Console) -> None:
    console.trials("r1", 3)
    c = console.logged_in()
    r = c.get("/ui/")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/html")
    assert 'hx-get="/ui/overview/panel"' in r.text
    assert 'hx-trigger="every 10s"' in r.text
    assert '<div class="big" id="n-train">40</div>' in r.text
    assert '<div class="big" id="n-trials">3</div>' in r.text
    assert r.text.count('href="/ui/rooms/r1"') >= 6  # three decisions, three reports
    panel = c.get("/ui/overview/panel")
    assert panel.status_code == 200
    assert "<html" not in panel.text
    assert 'id="n-fleet">2<' in panel.text


def test_rooms_lists_sorts_filters_and_pages(console: Console) -> None:
    console.trials("r1", 4)
    console.trials("r2", 2)
    c = console.logged_in()
    r = c.get("/ui/rooms?size=20")
    assert r.status_code == 200
    assert 'Rooms <span class="muted">(42)</span>' in r.text
    assert "page 1 of 3" in r.text
    assert r.text.count('<tr>\n<td><a href="/ui/rooms/') == 20
    by_trials = c.get("/ui/rooms?sort=trials&desc=1&size=20").text
    assert by_trials.index("/ui/rooms/r1") < by_trials.index("/ui/rooms/r2")
    assert by_trials.index("/ui/rooms/r2") < by_trials.index("/ui/rooms/train-0000")
    fleet = c.get("/ui/rooms?split=fleet").text
    assert "(2)" in fleet
    assert "train-0000" not in fleet
    named = c.get("/ui/rooms?name=0039").text
    assert "(1)" in named
    assert "/ui/rooms/train-0039" in named
    last = c.get("/ui/rooms?size=20&page=3").text
    assert "page 3 of 3" in last
    assert "/ui/rooms/r2" in last
    assert c.get("/ui/rooms?sort=nonsense").status_code == 422
    assert c.get("/ui/rooms?split=moon").status_code == 422


def test_rooms_csv_has_the_same_rows(console: Console) -> None:
    console.trials("r1", 4, coverage=0.5)
    c = console.logged_in()
    r = c.get("/ui/rooms.csv?split=fleet&sort=trials&desc=1")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert [x["room_id"] for x in rows] == ["r1", "r2"]
    assert rows[0]["trials"] == "4"
    assert rows[0]["best_machine_id"]
    assert 0.5 <= float(rows[0]["best_mean"]) <= 0.54
    assert rows[1]["trials"] == "0"


def test_the_rooms_page_and_api_take_a_handful_of_statements(console: Console) -> None:
    for room in ("r1", "r2"):
        console.trials(room, 3)
    c = console.logged_in()
    reader, writer = app_engines(console)
    with statements(reader) as seen:
        assert c.get("/rooms?limit=40", headers=console.op).status_code == 200
    assert 2 <= len(seen) <= 4, seen
    with statements(reader, writer) as seen, statements(writer) as written:
        assert c.get("/ui/rooms?size=50").status_code == 200
    assert 2 <= len(seen) <= 5, seen
    assert written == [] or reader is writer  # the pages only read, on the reader


def test_a_room_shows_its_chart_machines_decisions_and_strategy(console: Console) -> None:
    console.trials("r1", 5)
    c = console.logged_in()
    r = c.get("/ui/rooms/r1")
    assert r.status_code == 200
    assert 'id="coverage-chart"' in r.text
    # ten machines (the last pick's row marked) and five decisions
    assert r.text.count('<tr><td class="num">') == 9 + 5
    assert r.text.count('<tr class="last-pick"><td class="num">') == 1
    assert "◀ last pick" in r.text
    assert 'id="strategy-form"' in r.text
    chart = drawn(c, "/ui/rooms/r1/coverage.png")
    assert chart.status_code == 200
    assert chart.headers["content-type"] == "image/png"
    assert chart.content[:8] == b"\x89PNG\r\n\x1a\n"
    tag = chart.headers["etag"]
    assert c.get("/ui/rooms/r1/coverage.png", headers={"If-None-Match": tag}).status_code == 304
    console.trials("r1", 1)
    again = c.get("/ui/rooms/r1/coverage.png", headers={"If-None-Match": tag})
    assert again.status_code == 200
    assert again.headers["etag"] != tag


def test_an_unknown_room_is_a_404_page(console: Console) -> None:
    c = console.logged_in()
    for path in ("/ui/rooms/nowhere", "/ui/rooms/nowhere/coverage.png"):
        r = c.get(path)
        assert r.status_code == 404
        assert r.headers["content-type"].startswith("text/html")
        assert "no room &#39;nowhere&#39;" in r.text


def test_a_strategy_change_needs_confirmation_and_shows_through_the_api(console: Console) -> None:
    c = console.logged_in()
    csrf = console.form("/ui/rooms/r1")
    unconfirmed = c.post(
        "/ui/rooms/r1/strategy", data={"csrf": csrf, "strategy": "ucb"}, headers=ORIGIN
    )
    assert unconfirmed.status_code == 422
    assert 'id="confirm-error"' in unconfirmed.text
    bad = c.post(
        "/ui/rooms/r1/strategy",
        headers=ORIGIN,
        data={"csrf": csrf, "strategy": "ucb", "c": "lots", "confirm": "yes"},
    )
    assert bad.status_code == 422
    assert '<div class="field-error" id="c-error">a number, please</div>' in bad.text
    assert c.get("/rooms/r1", headers=console.op).json()["strategy"] == "neo"
    ok = c.post(
        "/ui/rooms/r1/strategy",
        headers=ORIGIN,
        follow_redirects=False,
        data={"csrf": csrf, "strategy": "ucb", "c": "0.5", "confirm": "yes"},
    )
    assert ok.status_code == 303
    assert c.get("/rooms/r1", headers=console.op).json()["strategy"] == "ucb"
    shown = c.get(ok.headers["location"])
    assert 'id="changed"' in shown.text
    assert '<div class="big" id="strategy">ucb</div>' in shown.text


def test_trial_counts_are_kept_incrementally_and_match_sql(console: Console) -> None:
    from sqlalchemy import func, select

    from server.db.models import Trial
    from server.services.fleet import TrialCounts

    console.trials("r1", 4)
    counts = TrialCounts()
    counts.LAG = 2
    with console.engine.connect() as conn:
        first = counts.get(conn)
    console.trials("r2", 3)
    console.trials("r1", 1)
    with console.engine.connect() as conn:
        now = counts.get(conn)
        truth = {
            int(r): (int(n), int(m))
            for r, n, m in conn.execute(
                select(Trial.room_id, func.count(), func.max(Trial.id)).group_by(Trial.room_id)
            )
        }
    assert sum(n for n, _ in first.values()) == 4
    assert now == truth
    assert sorted(n for n, _ in now.values()) == [3, 5]


def test_room_summaries_are_kept_until_their_room_changes(console: Console) -> None:
    console.trials("r1", 2, coverage=0.3)
    c = console.logged_in()
    reader, writer = app_engines(console)
    assert c.get("/ui/rooms?split=fleet").status_code == 200
    with statements(reader, writer) as seen:
        assert c.get("/ui/rooms.csv?split=fleet").status_code == 200
    assert not [s for s in seen if "room_machine_stats" in s]  # both rooms' summaries kept
    console.trials("r1", 1, coverage=0.9)
    with statements(reader, writer) as seen:
        r = c.get("/ui/rooms.csv?split=fleet")
    assert len([s for s in seen if "room_machine_stats" in s]) == 1  # r1's summary, made again
    rows = {x["room_id"]: x for x in csv.DictReader(io.StringIO(r.text))}
    api = c.get("/rooms/r1", headers=console.op).json()
    best = max(api["machines"], key=lambda m: (m["mean"], -m["machine_id"]))
    assert rows["r1"]["trials"] == "3"
    assert float(rows["r1"]["best_mean"]) == pytest.approx(best["mean"], abs=1e-6)
    ok = c.post(
        "/ui/rooms/r2/strategy",
        headers=ORIGIN,
        follow_redirects=False,
        data={"csrf": console.form("/ui/rooms/r2"), "strategy": "ucb", "confirm": "yes"},
    )
    assert ok.status_code == 303
    rows = {x["room_id"]: x for x in csv.DictReader(io.StringIO(c.get("/ui/rooms.csv").text))}
    assert rows["r2"]["strategy"] == "ucb"  # a room's row changed: its summary is made again


def test_summaries_outlive_a_reload_of_the_same_library_only(console: Console) -> None:
    import dataclasses

    from server.services.fleet import SummaryCache

    state = console.client.app.state.fleetrec  # type: ignore[attr-defined]
    first = state.library.get()
    again = state.library.get()  # no TTL in these tests: read again, a new library
    assert first is not again
    digest = SummaryCache.digest(first)
    assert SummaryCache.digest(again) == digest
    other_r = dataclasses.replace(first, R=first.R * 0.5)
    joined = dataclasses.replace(first, own_row={41: 40})
    assert len({digest, SummaryCache.digest(other_r), SummaryCache.digest(joined)}) == 3
