"""The console in a real browser: Debian's Chromium driven by Playwright, headless.

The server is the real app on uvicorn on loopback, over a seeded database with some fleet
history. When a test fails, a screenshot of its page is kept under ``test-artifacts/browser``.
With ``FLEETREC_SCREENSHOTS=DIR`` the main pages are also photographed into DIR (the README's
pictures in ``docs/img`` come from such a run).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import httpx
import pytest
from sqlalchemy import Connection, insert, update

from fleetrec.live import InProcessServer
from fleetrec.pictures import draw_pictures
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.db.models import BankRun, Room
from server.services.results import store_evaluation
from server.services.tokens import create_token
from server.settings import Settings
from tests.server.world import seed_database
from tests.system import require

pytestmark = pytest.mark.slow  # a system test: outside the quick tier

if TYPE_CHECKING:
    from playwright.sync_api import Browser, Page

CHROMIUM = Path(os.environ.get("FLEETREC_CHROMIUM", "/usr/bin/chromium"))
REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts" / "browser"
DEMO = REPO / "docs" / "results" / "demo" / "demo.json"
BAD_MACHINE = '{"states": [{"name": "go", "instruction": {"kind": "drive", "v": 1, "w": 0}}],'
BAD_MACHINE += (
    ' "initial": "go", "transitions": [{"from": "go", "on": "collision", "to": ["dock"]}]}'
)


class Site:
    """The served console, its tokens and a JSON client."""

    def __init__(self, base: str, operator: str, robot: str) -> None:
        self.base, self.operator, self.robot = base, operator, robot
        self.api = httpx.Client(base_url=base, headers={"Authorization": f"Bearer {operator}"})

    def fleet(self, rooms: tuple[str, ...], trials: int) -> None:
        """Decided and reported trials in ``rooms``, as robots would send them."""
        bot = {"Authorization": f"Bearer {self.robot}"}
        for i in range(trials):
            for k, room in enumerate(rooms):
                d = self.api.post("/recommend", json={"room_id": room}, headers=bot).json()
                cov = 0.25 + 0.5 * ((i * 7 + k * 3) % 11) / 11
                r = self.api.post(
                    "/report", headers=bot, json={"decision_id": d["decision_id"], "coverage": cov}
                )
                assert r.status_code == 201, r.text


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Site]:
    url = f"sqlite:///{tmp_path_factory.mktemp('browser') / 'console.db'}"
    engine = create_db_engine(url)
    upgrade(engine)
    seed_database(engine)
    rooms = ["kitchen", "hall", "bedroom"]
    with engine.begin() as conn:
        operator = create_token(conn=conn, role="operator", label="operator-alice")
        robot = create_token(conn=conn, role="robot", room_names=rooms, label="vacuum-1")
        on_test_maps(conn, rooms)
        store_evaluation(conn=conn, text=DEMO.read_text(), label="fleetrec demo")
    app = create_app(Settings(database_url=url, library_ttl_s=0.0, token_cache_s=0))
    with InProcessServer(app) as base:
        s = Site(base, operator, robot)
        s.fleet(tuple(rooms), 25)
        draw_pictures(engine)  # the machines' runs and the rooms' maps (fleetrec does this)
        yield s
        s.api.close()
    engine.dispose()


def on_test_maps(conn: Connection, rooms: list[str]) -> None:
    """Test rooms with a bank of runs (cov_o known), and the fleet's rooms on their maps."""
    for j, name in enumerate(rooms):
        test_id = conn.execute(
            insert(Room)
            .values(name=f"test-{j:04d}", split="test", origin="generated", rows=0, cols=0,
                    cell_m=0.0254, meta=json.dumps({"seed": 7, "index": j}))
            .returning(Room.id)
        ).scalar_one()  # fmt: skip
        conn.execute(insert(BankRun), [
            {"room_id": test_id, "machine_id": m, "rep": 0, "coverage": 0.5 + m / 50, "seed": 0}
            for m in range(1, 11)
        ])  # fmt: skip
        meta = json.dumps({"ref": f"generated:7:{j}"})
        conn.execute(update(Room).where(Room.name == name).values(meta=meta))


ERRORS: dict[int, list[str]] = {}
"""The script errors each open page logged, by ``id`` of the page."""


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    require(CHROMIUM.exists(), f"Chromium at {CHROMIUM}", "chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=str(CHROMIUM),
            headless=True,
            args=[
                "--disable-background-networking",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-dev-shm-usage",
                "--no-first-run",
            ],
        )
        yield b
        b.close()


@pytest.fixture
def page(browser: Browser, request: pytest.FixtureRequest) -> Iterator[Page]:
    context = browser.new_context(viewport={"width": 1360, "height": 900})
    pg = context.new_page()
    errors: list[str] = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    ERRORS[id(pg)] = errors
    yield pg
    failed = getattr(request.node, "rep_call", None)
    if failed is not None and failed.failed:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / f"{request.node.name}.png"), full_page=True)
    ERRORS.pop(id(pg), None)
    context.close()


def photograph(pg: Page, name: str) -> None:
    """Keep a picture of the page for the README when FLEETREC_SCREENSHOTS names a folder."""
    folder = os.environ.get("FLEETREC_SCREENSHOTS")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        pg.wait_for_load_state("networkidle")
        pg.screenshot(path=str(Path(folder) / f"console-{name}.png"))


def log_in(pg: Page, site: Site, token: str | None = None) -> None:
    pg.goto(site.base + "/ui/")
    pg.fill("input[name=token]", token or site.operator)
    pg.click("button[type=submit]")


# The flows of the issue, one test each -----------------------------------------------------


def test_log_in_and_see_the_overview(page: Page, site: Site) -> None:
    pg = page
    pg.goto(site.base + "/ui/rooms")
    assert pg.url.endswith("/ui/login")
    log_in(pg, site)
    pg.wait_for_url("**/ui/")
    assert pg.text_content("#n-fleet") == "3"
    assert pg.text_content("#n-trials") == "75"
    assert pg.evaluate("typeof htmx") == "object"
    photograph(pg, "overview")
    assert ERRORS[id(pg)] == []  # no CSP violation, no script error


def test_the_rooms_list_sorts_and_filters(page: Page, site: Site) -> None:
    pg = page
    log_in(pg, site)
    pg.click("header nav >> text=Rooms")
    pg.click("#rooms th >> text=trials")
    pg.click("#rooms th >> text=trials")  # descending
    first = pg.text_content("#rooms tbody tr:first-child td:nth-child(4)")
    assert first == "25"
    photograph(pg, "rooms")
    pg.select_option("select[name=split]", "fleet")
    pg.click("form.filters button")
    assert pg.locator("#rooms tbody tr").count() == 3
    assert ERRORS[id(pg)] == []


def test_a_rooms_chart_loads(page: Page, site: Site) -> None:
    pg = page
    log_in(pg, site)
    pg.goto(site.base + "/ui/rooms/kitchen")
    chart = pg.locator("#coverage-chart")
    chart.wait_for()
    pg.wait_for_function("document.querySelector('#coverage-chart').complete")
    assert pg.evaluate("document.querySelector('#coverage-chart').naturalWidth") == 800
    assert pg.locator("#predictions tr").count() == 11
    pg.wait_for_function("document.querySelector('#room-map img').complete")
    assert pg.evaluate("document.querySelector('#room-map img').naturalWidth") > 300
    photograph(pg, "room")
    assert ERRORS[id(pg)] == []


def test_a_strategy_change_shows_through_the_json_api(page: Page, site: Site) -> None:
    pg = page
    log_in(pg, site)
    pg.goto(site.base + "/ui/rooms/hall")
    pg.select_option("#strategy-form select[name=strategy]", "ucb")
    pg.click("#strategy-form button")
    assert "tick to confirm" in (pg.text_content("#confirm-error") or "")
    assert site.api.get("/rooms/hall").json()["strategy"] == "neo"
    pg.select_option("#strategy-form select[name=strategy]", "ucb")
    pg.check("#strategy-form input[name=confirm]")
    pg.click("#strategy-form button")
    pg.wait_for_selector("#changed")
    assert pg.text_content("#strategy") == "ucb"
    assert site.api.get("/rooms/hall").json()["strategy"] == "ucb"


def test_a_bad_machine_upload_shows_its_error_at_the_field(page: Page, site: Site) -> None:
    pg = page
    log_in(pg, site)
    pg.goto(site.base + "/ui/machines")
    photograph(pg, "machines")
    pg.fill("#machine-form input[name=name]", "docking")
    pg.fill("#machine-form textarea[name=machine]", BAD_MACHINE)
    pg.click("#machine-form button")
    # the error is swapped in when the server's answer arrives: wait for it
    pg.wait_for_selector("#machine-error:not(:empty)")
    error = pg.locator("#machine-error")
    assert "transitions[0].to[0]: unknown state 'dock'" in (error.text_content() or "")
    assert pg.get_attribute("#machine-form textarea", "aria-invalid") == "true"
    assert pg.input_value("#machine-form input[name=name]") == "docking"
    assert site.api.get("/machines?library=false").json() == []


def test_a_revoked_tokens_session_is_logged_out(page: Page, site: Site) -> None:
    pg = page
    made = site.api.post("/tokens", json={"role": "operator", "label": "temp"}).json()
    log_in(pg, site, made["token"])
    pg.wait_for_url("**/ui/")
    pg.goto(site.base + "/ui/tokens")
    assert pg.url.endswith("/ui/tokens")
    photograph(pg, "tokens")
    assert site.api.delete(f"/tokens/{made['token_id']}").status_code == 200
    pg.reload()
    assert pg.url.endswith("/ui/login")


def test_a_robot_token_is_refused(page: Page, site: Site) -> None:
    pg = page
    log_in(pg, site, site.robot)
    error = pg.locator("#token-error")
    assert "robot tokens cannot log in" in (error.text_content() or "")
    assert pg.url.endswith("/ui/login")
    assert not [c for c in pg.context.cookies() if c["name"] == "fleetrec_session"]


def test_a_post_without_the_csrf_token_is_refused(page: Page, site: Site) -> None:
    pg = page
    log_in(pg, site)
    pg.goto(site.base + "/ui/rooms/bedroom")
    pg.evaluate("document.querySelector('#strategy-form input[name=csrf]').remove()")
    pg.select_option("#strategy-form select[name=strategy]", "random")
    pg.check("#strategy-form input[name=confirm]")
    pg.click("#strategy-form button")
    assert "CSRF" in (pg.text_content("main") or "")
    assert site.api.get("/rooms/bedroom").json()["strategy"] == "neo"


def test_the_other_pages_render(page: Page, site: Site) -> None:
    pg = page
    log_in(pg, site)
    pg.wait_for_url("**/ui/")
    for name in ("matrix", "strategies", "activity", "audit"):
        pg.goto(f"{site.base}/ui/{name}")
        assert pg.locator("h1").count() == 1
        photograph(pg, name)
    pg.goto(site.base + "/ui/strategies")
    assert pg.text_content("#fleet-regret tr.fleet-row td:first-child") == "neo"
    assert pg.text_content("#fleet-regret tr.fleet-row td:nth-child(4)") == "3"
    pg.wait_for_function("document.querySelector('#fleet-chart').complete")
    assert pg.evaluate("document.querySelector('#fleet-chart').naturalWidth") == 800
    pg.goto(site.base + "/ui/matrix")
    pg.wait_for_function("document.querySelector('#matrix').complete")
    pg.click("#matrix", position={"x": 80, "y": 52})
    assert "train-0000" in (pg.text_content("h1") or "")
    assert ERRORS[id(pg)] == []
