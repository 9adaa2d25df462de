"""The console's new reads and writes on both engines: pictures stored and served, the fleet's
regret, the rooms' statements (SQLite and PostgreSQL)."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from fleetrec.build.executor import InlineExecutor
from fleetrec.build.pipeline import run_build
from fleetrec.pictures import draw_pictures
from recommend.config import RecommenderConfig
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.db.models import Room
from server.services.catalogue import room_map, room_map_png
from server.services.results import fleet_regret, oracles
from server.services.tokens import create_token
from server.settings import Settings
from tests.ui.built import TEST_MAP, TINY, add_trials, app_engines, fleet_room, statements
from tests.ui.console import BASE, Console, log_in


def test_pictures_and_the_fleet_regret(db_url: str) -> None:
    engine = create_db_engine(db_url)
    upgrade(engine)
    run_build(engine, TINY, InlineExecutor(), progress=False)
    fleet_room(engine, "f0", TEST_MAP.format(0))
    covs = [0.2, 0.3, 0.25]
    add_trials(engine, "f0", [(2, c) for c in covs])
    assert draw_pictures(engine) == 1
    with engine.connect() as conn:
        ids = dict(conn.execute(select(Room.name, Room.id)).all())
        shown = room_map(conn=conn, room_id=ids["f0"])
        png = room_map_png(conn=conn, room_id=ids["f0"])
        oracle = oracles(conn=conn)
        regret = fleet_regret(conn=conn, oracle=oracle)
    assert (shown.has_map, shown.machine_id, shown.basis) == (True, 2, "trials")
    assert shown.mean == pytest.approx(0.25)
    assert png.startswith(b"\x89PNG")
    best = oracle[ids["f0"]]
    want = np.mean((best - np.array(covs)) / best)
    assert regret.strategies["neo"]["final_regret"] == pytest.approx(want)
    settings = Settings(database_url=db_url, library_ttl_s=0.0, token_cache_s=0,
                        recommender=RecommenderConfig(min_overlap=1))  # fmt: skip
    with engine.begin() as conn:
        operator = create_token(conn=conn, role="operator")
    with TestClient(create_app(settings), base_url=BASE) as client:
        c = log_in(client, operator)
        assert c.get("/ui/rooms/f0/map.png").content == png
        assert f"{want:.3f}" in c.get("/ui/strategies").text
    engine.dispose()


def test_the_rooms_pages_read_on_the_reader(console_any: Console) -> None:
    console_any.trials("r1", 3)
    c = console_any.logged_in()
    reader, writer = app_engines(console_any)
    for path in ("/ui/rooms?split=fleet", "/ui/rooms/r1", "/ui/", "/ui/machines"):
        with statements(reader, writer) as seen, statements(writer) as written:
            assert c.get(path).status_code == 200, path
        assert 1 <= len(seen) <= 8, (path, seen)
        assert written == [] or reader is writer, path
