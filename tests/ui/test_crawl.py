"""The console crawler of ``fleetrec bench load --console``: it signs in and opens every page
and image it reaches, and never leaves /ui or logs itself out."""

from __future__ import annotations

import contextlib
import os
import time

import pytest

from fleetrec.bench.crawl import _under_ui, crawl, crawl_process, crawl_result
from fleetrec.live import InProcessServer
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


@pytest.mark.slow  # a process of its own
def test_the_crawler_in_a_process_of_its_own_runs_at_its_niceness(console: Console) -> None:
    """``crawl_process``: the crawl in a child process at the niceness asked (``bench load
    --crawler-nice``), its result read back."""
    with InProcessServer(console.client.app) as base:
        proc = crawl_process(base, console.operator, nice=7, max_pages=12)
        seen = set()
        while proc.poll() is None and 7 not in seen:
            with contextlib.suppress(OSError):  # read while it runs (0 until it lowers itself)
                seen.add(os.getpriority(os.PRIO_PROCESS, proc.pid))
            time.sleep(0.01)
        out = crawl_result(proc)
    assert seen <= {0, 7}
    assert 7 in seen
    assert out["failures"] == 0, out["failed"]
    assert out["pages"] == 12
    assert out["images"] >= 1
