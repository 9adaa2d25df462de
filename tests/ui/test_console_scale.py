"""The console at the paper's size in a real browser: every page loads within the budget.

One database for the session, made to look like the paper's (``fleetrec bench ui``'s seeding:
1,000 training rooms over 200 library machines, 526 test rooms with a bank, 1,000 fleet rooms and
140,000 machines in all; fewer trials than the bench's, to keep the set-up short), served by a
fresh (cold) server; Debian's Chromium opens every console page twice (cold, then warm). The
3 s budget is the product's requirement, not a benchmark: the timings are not asserted below it.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest

from fleetrec.bench.ui_browser import (
    CHROMIUM,
    LOAD_BUDGET_S,
    PAGES,
    chromium,
    load_times,
    log_in,
    seed_paper_console,
)
from fleetrec.live import InProcessServer
from server.app import create_app
from server.settings import Settings
from tests.system import require

if TYPE_CHECKING:
    from playwright.sync_api import Browser

pytestmark = pytest.mark.slow  # a system test: outside the quick tier


@pytest.fixture(scope="session")
def paper_db(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, str]:
    """The paper-sized console database (about 10 s to make) and an operator's token."""
    url = f"sqlite:///{tmp_path_factory.mktemp('paper') / 'console.db'}"
    return url, seed_paper_console(url, trials=20_000, bank_reps=1)


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    require(CHROMIUM.exists(), f"Chromium at {CHROMIUM}", "chromium")
    with chromium() as b:
        yield b


def test_every_page_loads_within_the_budget_on_a_cold_server(
    browser: Browser, paper_db: tuple[str, str]
) -> None:
    url, token = paper_db
    app = create_app(Settings(database_url=url))
    with InProcessServer(app) as base:
        timings = load_times(browser, base, token)
    assert [t["page"] for t in timings] == list(PAGES)
    slow = [
        (t["page"], visit, t[visit]["load_ms"])
        for t in timings
        for visit in ("cold", "warm")
        if t[visit]["load_ms"] > LOAD_BUDGET_S * 1000
    ]
    assert slow == [], timings
    assert {t[v]["status"] for t in timings for v in ("cold", "warm")} <= {0, 200}, timings


def test_the_machines_page_loads_its_images_lazily(
    browser: Browser, paper_db: tuple[str, str]
) -> None:
    url, token = paper_db
    with InProcessServer(create_app(Settings(database_url=url))) as base:
        context = browser.new_context(viewport={"width": 1360, "height": 900})
        try:
            pg = context.new_page()
            log_in(pg, base, token)
            asked: list[str] = []
            pg.on("request", lambda r: asked.append(r.url) if r.url.endswith(".png") else None)
            pg.goto(base + "/ui/machines", wait_until="load")
            images = pg.locator("#machine-cards img")
            assert images.count() == 2 * 24  # a page of 24 cards: a run and a diagram each
            lazy = images.evaluate_all("els => els.filter(e => e.loading === 'lazy').length")
            assert lazy == images.count()
            assert 0 < len(asked) < images.count()  # those far below the fold wait
            assert pg.locator("a[rel=next]").first.get_attribute("href") == (
                "/ui/machines?show=library&page=2"
            )
        finally:
            context.close()
