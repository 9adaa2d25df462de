"""The main job on a tiny scale: a database, the server in-process, fleets over HTTP, regret."""

from __future__ import annotations

import json
import re
import statistics
from pathlib import Path

import pytest
from sqlalchemy import select

from fleetrec.build.params import BuildParams
from fleetrec.demo import STRATEGIES, print_table, run_demo
from recommend.config import RecommenderConfig
from server.db.engine import create_db_engine
from server.db.models import BankRun, Room, Trial
from simulator.settings import SimSettings

pytestmark = pytest.mark.slow  # a system test: outside the quick tier


def regret_from_the_database(db: Path) -> dict[str, list[float]]:
    """Per strategy, each room's average fractional regret: its reported trials against the best
    mean of the test bank of the build's test room with the same grid (room i of each)."""
    engine = create_db_engine(f"sqlite:///{db}")
    with engine.connect() as conn:
        tests = conn.execute(select(Room.id).where(Room.split == "test").order_by(Room.id))
        bank = conn.execute(select(BankRun.room_id, BankRun.machine_id, BankRun.coverage)).all()
        runs: dict[tuple[int, int], list[float]] = {}
        for room, machine, cov in bank:
            runs.setdefault((room, machine), []).append(cov)
        best = [
            max(statistics.fmean(c) for (r, _), c in runs.items() if r == room)
            for room in tests.scalars()
        ]
        out: dict[str, list[float]] = {}
        for name in STRATEGIES:
            out[name] = []
            for i, cov_o in enumerate(best):
                covs = (
                    conn.execute(
                        select(Trial.coverage)
                        .join(Room, Room.id == Trial.room_id)
                        .where(Room.name == f"demo-{name}-{i:04d}")
                        .order_by(Trial.id)
                    )
                    .scalars()
                    .all()
                )
                out[name].append(statistics.fmean((cov_o - c) / cov_o for c in covs))
    engine.dispose()
    return out


def test_the_demo_runs_end_to_end(tmp_path: Path, capsys: object) -> None:
    sim = SimSettings(duration_s=30.0)
    build = BuildParams(train_rooms=24, library_rooms=6, candidates=8, test_rooms=3,
                        bank_runs=2, seed=1, sim=sim)  # fmt: skip
    config = RecommenderConfig(min_overlap=3)
    summary = run_demo(
        tmp_path, robots=3, trials=6, sim=sim, workers=1, build=build, recommender=config
    )
    assert set(summary["strategies"]) == set(STRATEGIES)
    assert summary["rooms"] == 3
    by_room = regret_from_the_database(tmp_path / "demo.db")
    for name, s in summary["strategies"].items():
        assert len(s["curve"]) == 6, name
        assert s["final_regret"] == pytest.approx(statistics.fmean(by_room[name]), rel=1e-12)
        assert s["stderr"] == pytest.approx(statistics.stdev(by_room[name]) / 3**0.5, rel=1e-9)
        rooms = summary["rooms_detail"][name]
        assert [r["trials"] for r in rooms] == [6, 6, 6]
        assert {r["strategy"] for r in rooms} == {name}
    for f in ("regret.png", "run.png", "demo.json", "demo.db"):
        assert (tmp_path / f).stat().st_size > 0, f
    doc = json.loads((tmp_path / "demo.json").read_text())
    assert doc["trials"] == 6
    assert doc["settings"]["recommender"] == config.model_dump(mode="json")
    print_table(summary)
    printed = capsys.readouterr().out  # type: ignore[attr-defined]
    assert "Neo-Bandit" in printed
    assert "Random search" in printed
    assert "neo-map (with the map)" in printed  # the map-aware strategy has its row
    rows = [line for line in printed.splitlines() if line.startswith("  ")]
    assert len(rows) == len(STRATEGIES)
    found = [re.search(r"-?\d\.\d{3} \(", line) for line in rows]
    assert all(found)
    assert len({m.end() for m in found if m}) == 1  # the regrets in one column (a negative too)
