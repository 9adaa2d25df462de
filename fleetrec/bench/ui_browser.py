"""The console's pages in a real browser: each page's server time and load time, cold and warm.

The paper-sized database of ``fleetrec/bench/ui.py`` is served by the real app (uvicorn on
loopback, in this process) and every console page is opened in headless Chromium (Debian's,
driven by Playwright): ``cold`` is its first visit after the server started, ``warm`` the next.
From the page's navigation timing: ``server_ms``, the request to the first byte of the answer;
``load_ms``, the navigation's start to the end of its load event (the page and everything it
loads at once: lazy images below the fold are not). ``LOAD_BUDGET_S`` is the product's
requirement for every page on a cold server.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fleetrec.bench.ui import IN_ALL, MACHINES, TEST, TRAIN, seed_console
from server.db import create_db_engine, upgrade
from server.services import create_token

if TYPE_CHECKING:
    from playwright.sync_api import Browser, Page

CHROMIUM = Path("/usr/bin/chromium")
LOAD_BUDGET_S = 3.0
"""Every console page reaches its load event within this on a cold server, at the paper's size."""
PAGES = (
    "/ui/",
    "/ui/rooms",
    "/ui/rooms/fleet-0007",
    "/ui/machines",
    "/ui/machines?show=other",
    "/ui/machines?show=other&page=5000",
    "/ui/machines/1",
    "/ui/machines/140000",
    "/ui/matrix",
    "/ui/strategies",
    "/ui/activity",
    "/ui/tokens",
    "/ui/audit",
)
"""Every console page (a room's and a machine's by example: machine 140000 is an older build's
candidate, whose diagram is not stored)."""
_TIMING = """() => {
  const n = performance.getEntriesByType("navigation")[0];
  return {server_ms: n.responseStart - n.requestStart, load_ms: n.loadEventEnd - n.startTime,
          status: n.responseStatus || 0};
}"""


@contextmanager
def chromium(executable: Path = CHROMIUM) -> Iterator[Browser]:
    """Headless Chromium at ``executable`` (Playwright never downloads one)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(executable),
            headless=True,
            args=["--disable-background-networking", "--no-sandbox", "--disable-gpu",
                  "--disable-dev-shm-usage", "--no-first-run"],
        )  # fmt: skip
        try:
            yield browser
        finally:
            browser.close()


def seed_paper_console(url: str, *, trials: int, bank_reps: int) -> str:
    """Upgrade and seed the paper-sized console database at ``url``; an operator's token."""
    engine = create_db_engine(url)
    try:
        upgrade(engine)
        seed_console(engine, trials=trials, bank_reps=bank_reps)
        with engine.begin() as conn:
            return create_token(conn=conn, role="operator", label="bench")
    finally:
        engine.dispose()


def log_in(pg: Page, base: str, token: str) -> None:
    """Log the browser page in with an operator's token."""
    pg.goto(base + "/ui/login")
    pg.fill("input[name=token]", token)
    pg.click("button[type=submit]")
    pg.wait_for_url(base + "/ui/")


def visit(pg: Page, url: str, timeout_s: float = 60.0) -> dict[str, Any]:
    """Open ``url`` and wait for its load event; its navigation timing."""
    pg.goto(url, wait_until="load", timeout=timeout_s * 1000)
    timing: dict[str, Any] = pg.evaluate(_TIMING)
    return {k: round(v, 1) if isinstance(v, float) else v for k, v in timing.items()}


def load_times(
    browser: Browser, base: str, token: str, pages: Sequence[str] = PAGES
) -> list[dict[str, Any]]:
    """Each page's timing on its first visit (``cold``) and its next (``warm``)."""
    context = browser.new_context(viewport={"width": 1360, "height": 900})
    try:
        pg = context.new_page()
        log_in(pg, base, token)
        cold = [visit(pg, base + p) for p in pages]
        warm = [visit(pg, base + p) for p in pages]
    finally:
        context.close()
    return [{"page": p, "cold": c, "warm": w} for p, c, w in zip(pages, cold, warm, strict=True)]


def bench_ui_browser(
    *, trials: int = 300_000, bank_reps: int = 10, executable: Path = CHROMIUM
) -> dict[str, Any]:
    """Every page's server and load times, cold and warm, on a fresh paper-sized database."""
    from fleetrec.live import InProcessServer
    from server import Settings, create_app

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{Path(tmp) / 'console.db'}"
        t0 = time.perf_counter()
        token = seed_paper_console(url, trials=trials, bank_reps=bank_reps)
        seeded_s = time.perf_counter() - t0
        with (
            chromium(executable) as browser,
            InProcessServer(create_app(Settings(database_url=url))) as base,
        ):
            pages = load_times(browser, base, token)
    return {
        "load_average": {
            "before": [round(x, 2) for x in load_before],
            "after": [round(x, 2) for x in os.getloadavg()],
        },
        "seed_s": round(seeded_s, 1),
        "database": {
            "train": TRAIN,
            "test": TEST,
            "library": MACHINES,
            "machines_in_all": IN_ALL,
            "trials": trials,
            "bank_reps": bank_reps,
        },
        "budget_ms": LOAD_BUDGET_S * 1000,
        "pages": pages,
    }
