"""The main job on a tiny scale: a database, the server in-process, fleets over HTTP, regret."""

from __future__ import annotations

import json
from pathlib import Path

from fleetrec.build.params import BuildParams
from fleetrec.demo import STRATEGIES, print_table, run_demo
from server.recommend.config import RecommenderConfig
from simulator.settings import SimSettings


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
    for name, s in summary["strategies"].items():
        assert len(s["curve"]) == 6, name
        assert -1.0 < s["final_regret"] < 1.0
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
