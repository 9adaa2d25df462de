"""The strategies page from the database's own trials: regret against the test bank's best.

The tiny build's two test rooms have a bank of runs, so their cov_o is known; fleet rooms on
their maps (and a test room itself) get trials of known strategies, and the page's table must be
what ``fleetrec evaluate``'s statistics make of the same coverages.
"""

from __future__ import annotations

import re
import threading
import time
from typing import Any
from unittest.mock import patch

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import Engine, func, select

from fleetrec.experiment.stats import accumulated, curve_summary, fractional_regret
from recommend import RecommenderConfig
from server.app import create_app
from server.db.models import BankRun, Room
from server.services import results
from server.services.results import FleetTrials, fleet_regret, oracles
from server.services.tokens import create_token
from server.settings import Settings
from server.ui import charts, pages_library
from tests.ui.built import TEST_MAP, add_trials, fleet_room
from tests.ui.console import BASE, drawn, log_in

COVERAGES = {
    "neo-0": [0.30, 0.42, 0.40, 0.45, 0.41],
    "neo-1": [0.20, 0.35, 0.33, 0.38],
    "ucb-0": [0.10, 0.25, 0.30, 0.22, 0.28],
}


def cov_o(engine: Engine) -> dict[str, float]:
    """Each test room's best mean over its bank, by name."""
    with engine.connect() as conn:
        rows = conn.execute(
            select(Room.name, BankRun.machine_id, func.avg(BankRun.coverage))
            .join(Room, Room.id == BankRun.room_id)
            .group_by(Room.name, BankRun.machine_id)
        ).all()
    best: dict[str, float] = {}
    for name, _, mean in rows:
        best[name] = max(best.get(name, 0.0), float(mean))
    return best


def names_of_test_rooms(engine: Engine) -> list[str]:
    with engine.connect() as conn:
        q = select(Room.name).where(Room.split == "test").order_by(Room.id)
        return list(conn.execute(q).scalars())


def fleet(engine: Engine) -> None:
    """Rooms on the test rooms' maps with one strategy each, one mixed, one without a map."""
    for name, ref in (("neo-0", 0), ("neo-1", 1), ("ucb-0", 0), ("mixed", 1), ("blind", None)):
        fleet_room(engine, name, None if ref is None else TEST_MAP.format(ref))
    for name, covs in COVERAGES.items():
        add_trials(engine, name, [(1, c) for c in covs], strategy=name.split("-")[0])
    add_trials(engine, "mixed", [(1, 0.3), (2, 0.3)], strategy="neo")
    add_trials(engine, "mixed", [(1, 0.3)], strategy="ucb")
    add_trials(engine, "blind", [(1, 0.3)] * 5, strategy="random")
    add_trials(engine, names_of_test_rooms(engine)[1], [(2, 0.5), (1, 0.1), (2, 0.45)], "random")


def expected(best: list[float], covs: list[list[float]], h: int) -> dict[str, object]:
    """What ``fleetrec evaluate`` reckons of these rooms at trial ``h``."""
    c = np.array([x[:h] for x in covs])
    return curve_summary(accumulated(fractional_regret(np.array(best)[:, None], c)))


def test_the_fleet_regret_is_evaluate_s_regret_of_the_same_coverages(
    built_engine: Engine,
) -> None:
    fleet(built_engine)
    tests, best = names_of_test_rooms(built_engine), cov_o(built_engine)
    with built_engine.connect() as conn:
        oracle = oracles(conn=conn)
        ids = dict(conn.execute(select(Room.name, Room.id)).all())
        default = fleet_regret(conn=conn, oracle=oracle)
        at4 = fleet_regret(conn=conn, oracle=oracle, horizon=4)
    assert oracle[ids["neo-0"]] == oracle[ids["ucb-0"]] == pytest.approx(best[tests[0]])
    assert oracle[ids["neo-1"]] == oracle[ids["mixed"]] == pytest.approx(best[tests[1]])
    assert ids["blind"] not in oracle
    assert (default.known, default.counted, default.mixed) == (6, 4, 1)
    assert default.trials == (3, 5)
    assert default.horizon == 4  # the median room's trial count (the lower of the middle two)
    b0, b1 = best[tests[0]], best[tests[1]]
    neo = expected([b0, b1], [COVERAGES["neo-0"], COVERAGES["neo-1"]], 4)
    assert at4.strategies["neo"]["rooms"] == 2
    assert at4.strategies["neo"]["final_regret"] == pytest.approx(neo["final_regret"])
    assert at4.strategies["neo"]["stderr"] == pytest.approx(neo["stderr"])
    assert at4.strategies["neo"]["curve"] == pytest.approx(neo["curve"], abs=1e-6)
    assert at4.strategies["random"] == {
        "final_regret": None, "stderr": None, "rooms": 0, "short": 1, "curve": []
    }  # fmt: skip
    with built_engine.connect() as conn:
        at5 = fleet_regret(conn=conn, oracle=oracle, horizon=5)
    ucb = expected([b0], [COVERAGES["ucb-0"]], 5)
    assert at5.strategies["ucb"]["final_regret"] == pytest.approx(ucb["final_regret"])
    assert (at5.strategies["neo"]["rooms"], at5.strategies["neo"]["short"]) == (1, 1)
    assert at5.strategies["neo"]["stderr"] == 0.0


def test_the_strategies_page_shows_the_fleet_table_and_curves(
    built_engine: Engine, built_client: TestClient
) -> None:
    empty = built_client.get("/ui/strategies")
    assert 'id="no-fleet-regret"' in empty.text
    fleet(built_engine)
    r = built_client.get("/ui/strategies?horizon=4")
    assert r.status_code == 200
    rows = re.findall(
        r'<tr class="fleet-row"><td>([a-z]+)</td><td class="num">([0-9.–-]+)</td>', r.text
    )
    with built_engine.connect() as conn:
        oracle = oracles(conn=conn)
        table = fleet_regret(conn=conn, oracle=oracle, horizon=4).strategies
    want = sorted((s["final_regret"], n) for n, s in table.items() if s["final_regret"] is not None)
    assert rows == [(n, f"{v:.3f}") for v, n in want] + [("random", "–")]
    assert "(left out, their strategy having changed: 1)" in r.text
    src = re.search(r'src="(/ui/strategies/fleet\.png\?[^"]+)"', r.text)
    assert src is not None
    chart = drawn(built_client, src.group(1).replace("&amp;", "&"))
    assert chart.status_code == 200
    assert chart.content.startswith(b"\x89PNG")
    tag = chart.headers["etag"]
    assert built_client.get("/ui/strategies/fleet.png?horizon=4", headers={
        "If-None-Match": tag}).status_code == 304  # fmt: skip
    add_trials(built_engine, "neo-1", [(1, 0.4)])
    again = built_client.get("/ui/strategies/fleet.png?horizon=4", headers={"If-None-Match": tag})
    assert again.status_code == 200
    assert again.headers["etag"] != tag
    assert built_client.get("/ui/strategies?horizon=0").status_code == 422


def test_the_kept_fleet_trials_read_only_what_is_new_and_agree_with_a_fresh_reckoning(
    built_engine: Engine,
) -> None:
    """``FleetTrials`` refreshed as trials and rooms come gives what reading everything gives."""
    kept = FleetTrials()
    with built_engine.connect() as conn:
        assert kept.refresh(conn, oracles(conn=conn)).regret().strategies == {}
    fleet(built_engine)
    with built_engine.connect() as conn:
        before = kept.refresh(conn, oracles(conn=conn)).regret(horizon=4)
        assert before == fleet_regret(conn=conn, oracle=kept.oracle, horizon=4)
    add_trials(built_engine, "neo-1", [(1, 0.5), (1, 0.55)], strategy="neo")  # new trials
    fleet_room(built_engine, "neo-2", TEST_MAP.format(0))  # a room joins, with its history
    add_trials(built_engine, "neo-2", [(1, 0.2)] * 6, strategy="neo")
    with built_engine.connect() as conn:
        oracle = oracles(conn=conn)
        after = kept.refresh(conn, oracle).regret(horizon=5)
        fresh = fleet_regret(conn=conn, oracle=oracle, horizon=5)
    assert after == fresh
    assert after.strategies["neo"]["rooms"] == 3  # neo-0, neo-1 (now 6 trials) and neo-2


def test_a_slow_first_reckoning_is_announced_and_then_shown(
    built_engine: Engine, built_client: TestClient
) -> None:
    """The page waits ``FLEET_WAIT_S`` at most for the fleet's regret; it says it is being
    reckoned, and the next visit shows the table."""
    fleet(built_engine)
    real = results.FleetTrials.refresh

    def slow(self: results.FleetTrials, *args: Any) -> results.FleetTrials:
        time.sleep(0.5)
        return real(self, *args)

    with (
        patch.object(pages_library, "FLEET_WAIT_S", 0.05),
        patch.object(charts, "WAIT_S", 0.05),
        patch.object(results.FleetTrials, "refresh", slow),
    ):
        first = built_client.get("/ui/strategies")
        assert first.status_code == 200
        assert 'id="fleet-reckoning"' in first.text
        chart = built_client.get("/ui/strategies/fleet.png")  # the curves: a placeholder too
        assert chart.headers["content-type"] == "image/svg+xml"
        deadline = time.monotonic() + 30.0  # the reckoning goes on: ask again until it is done
        while 'id="fleet-reckoning"' in (then := built_client.get("/ui/strategies")).text:
            assert time.monotonic() < deadline, "the fleet's regret was never reckoned"
            time.sleep(0.1)
    assert 'id="fleet-regret"' in then.text
    assert 'id="fleet-reckoning"' not in then.text


def test_the_console_reckons_the_fleet_s_regret_as_it_starts(built_engine: Engine) -> None:
    """A console app begins the fleet's regret at its start, in the background, before any
    page asks for it; an app whose console has a worker of its own does not."""
    fleet(built_engine)
    with built_engine.begin() as conn:
        operator = create_token(conn=conn, role="operator", label="alice")
    settings = Settings(database_url=str(built_engine.url), recommender=RecommenderConfig(
        min_overlap=1))  # fmt: skip
    started = threading.Event()
    real = results.FleetTrials.refresh

    def refresh(self: results.FleetTrials, *args: Any) -> results.FleetTrials:
        started.set()
        return real(self, *args)

    with (
        patch.object(results.FleetTrials, "refresh", refresh),
        TestClient(create_app(settings), base_url=BASE) as c,
    ):
        assert started.wait(30)  # begun by the start-up, before any page asked
        log_in(c, operator)
        deadline = time.monotonic() + 30.0
        with patch.object(pages_library, "FLEET_WAIT_S", 0.0):  # the page does not wait
            while 'id="fleet-reckoning"' in (first := c.get("/ui/strategies")).text:
                assert time.monotonic() < deadline
                time.sleep(0.05)
    assert 'id="fleet-regret"' in first.text
    robots_only = create_app(settings.model_copy(update={"console_port": 8099}))
    started.clear()
    with (
        patch.object(results.FleetTrials, "refresh", refresh),
        TestClient(robots_only, base_url=BASE) as c,
    ):
        moved = c.get("/ui/strategies", follow_redirects=False)
        assert moved.status_code == 307
        assert moved.headers["location"] == "http://testserver:8099/ui/strategies"
    assert not started.is_set()  # a robots' worker reckons no console's work
