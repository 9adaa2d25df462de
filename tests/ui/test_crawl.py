"""The console crawler of ``fleetrec bench load --console``: it signs in and opens every page
and image it reaches, and never leaves /ui or logs itself out."""

from __future__ import annotations

from fleetrec.bench.crawl import _under_ui, crawl
from tests.ui.console import BASE, Console


def test_links_are_kept_under_the_console_and_logout_and_csv_are_never_followed() -> None:
    base = "http://fleet"
    assert _under_ui(base, "/ui/rooms", "/ui/rooms?page=2&amp;sort=name") == (
        "/ui/rooms?page=2&sort=name"
    )
    assert _under_ui(base, "/ui/rooms", "r1") == "/ui/r1"
    assert _under_ui(base, "/ui/", "/docs") is None
    assert _under_ui(base, "/ui/", "https://example.org/ui/") is None
    assert _under_ui(base, "/ui/", "/ui/logout") is None
    assert _under_ui(base, "/ui/", "/ui/rooms.csv?split=fleet") is None
    assert _under_ui(base, "/ui/matrix", "/ui/matrix/cell") is None  # the heatmap's click
    assert _under_ui(base, "/ui/matrix", "/ui/matrix/cell?room=1&machine=2") == (
        "/ui/matrix/cell?room=1&machine=2"
    )


def test_the_crawler_opens_the_console_s_pages_and_images(console: Console) -> None:
    out = crawl(BASE, console.operator, client=console.client, parallel=1, max_pages=40)
    assert out["failures"] == 0, out["failed"]
    assert out["pages"] >= 8  # the overview, rooms, a room, machines, a machine, matrix, ...
    assert out["images"] >= 3
    # it signed in with a session of its own and kept it: the last page was still served
    assert console.client.get("/ui/rooms").status_code == 200
