"""What ``fleetrec demo --serve`` leaves for the console: its regret table and its rooms' maps.

The demo's fleets run on the build's test rooms' maps, so the strategies page must show, from the
database alone, the regret table the demo printed; and every room the fleets used has its map.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import func, select

from fleetrec.build.params import BuildParams
from fleetrec.demo import STRATEGIES, run_demo
from recommend.config import RecommenderConfig
from server.db.engine import create_db_engine
from server.db.models import Room, RoomPicture
from server.services.results import fleet_regret, oracles
from simulator.settings import SimSettings


@pytest.mark.slow
def test_the_demo_s_table_comes_back_from_its_database(tmp_path: Path) -> None:
    sim = SimSettings(duration_s=30.0)
    build = BuildParams(train_rooms=24, library_rooms=6, candidates=8, test_rooms=3,
                        bank_runs=2, seed=1, sim=sim)  # fmt: skip
    summary = run_demo(tmp_path, robots=3, trials=6, sim=sim, workers=1, build=build,
                       recommender=RecommenderConfig(min_overlap=3))  # fmt: skip
    engine = create_db_engine(f"sqlite:///{tmp_path / 'demo.db'}")
    with engine.connect() as conn:
        oracle = oracles(conn=conn)
        regret = fleet_regret(conn=conn, oracle=oracle)
        drawn = dict(
            conn.execute(
                select(Room.split, func.count())
                .join(RoomPicture, RoomPicture.room_id == Room.id)
                .group_by(Room.split)
            ).all()
        )
    engine.dispose()
    fleets = 3 * len(STRATEGIES)  # one fleet of 3 robots per strategy
    assert (regret.known, regret.counted, regret.mixed) == (3 + fleets, fleets, 0)
    assert regret.horizon == 6
    assert set(regret.strategies) == set(STRATEGIES)
    for name, s in summary["strategies"].items():
        got = regret.strategies[name]
        assert got["rooms"] == 3
        assert got["final_regret"] == pytest.approx(s["final_regret"], abs=1e-12)
        assert got["stderr"] == pytest.approx(s["stderr"], abs=1e-12)
        assert got["curve"] == pytest.approx(s["curve"], abs=1e-6)
    assert drawn == {"train": 24, "test": 3, "fleet": fleets}
