"""The experiment: statistics, strategy specs, and ``fleetrec evaluate`` on a small real build."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fleetrec.build.executor import InlineExecutor, PoolExecutor
from fleetrec.build.params import BuildParams
from fleetrec.build.pipeline import run_build
from fleetrec.cli import main
from fleetrec.experiment.data import ExperimentData, load_experiment_data, room_grids
from fleetrec.experiment.evaluate import EvaluateOptions, evaluate
from fleetrec.experiment.stats import accumulated, curve_summary, fractional_regret, paired_tests
from fleetrec.experiment.trials import StrategySpec, TrialsJob, trials_task
from fleetrec.experiment.tune_map import MAP_PARAMS, map_grid, ratio_score
from recommend.config import RecommenderConfig
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from simulator.settings import SimSettings

pytestmark = pytest.mark.slow  # the experiment on a real build: outside the quick tier

PARAMS = BuildParams(
    train_rooms=40, library_rooms=8, candidates=25, test_rooms=6, bank_runs=4, seed=5,
    sim=SimSettings(duration_s=30.0),
)  # fmt: skip
FOUR = ("random", "ucb", "recommender", "neo")
CONFIG = RecommenderConfig(k=5, c=0.01, min_overlap=3, noise_floor=0.02)
"""The recommender on this small build (a library of 8 machines)."""


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> str:
    url = f"sqlite:///{tmp_path_factory.mktemp('exp') / 'exp.db'}"
    engine = create_db_engine(url)
    upgrade(engine)
    run_build(engine, PARAMS, PoolExecutor(2), progress=False)
    engine.dispose()
    return url


def run(url: str, **kw: Any) -> dict[str, Any]:
    base = {
        "strategies": FOUR,
        "trials": 20,
        "recommender": CONFIG,
        "tune_rooms": 6,
        "tune_runs": 3,
    }
    opts = EvaluateOptions(**{**base, **kw})
    engine = create_db_engine(url)
    try:
        return evaluate(engine, opts, InlineExecutor(), progress=False)
    finally:
        engine.dispose()


def test_accumulated_regret_by_hand() -> None:
    r = fractional_regret(0.5, np.array([0.25, 0.5, 0.0, 0.5]))
    np.testing.assert_allclose(r, [0.5, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(accumulated(r), [0.5, 0.25, 0.5, 0.375])


def test_curve_summary_and_paired_tests() -> None:
    curves = np.array([[0.2, 0.1], [0.4, 0.3]])
    s = curve_summary(curves)
    assert s["final_regret"] == pytest.approx(0.2)
    assert s["stderr"] == pytest.approx(np.std([0.1, 0.3], ddof=1) / np.sqrt(2))
    assert s["band_low"][1] < 0.2 < s["band_high"][1]
    rng = np.random.default_rng(0)
    a = rng.random(30)
    tests = paired_tests({"a": a, "b": a + 0.1 + 0.01 * rng.random(30), "c": a.copy()})
    ab = next(t for t in tests if (t["a"], t["b"]) == ("a", "b"))
    assert ab["t_pvalue"] < 1e-6
    assert ab["a_better_rooms"] == 30
    ac = next(t for t in tests if (t["a"], t["b"]) == ("a", "c"))
    assert ac["t_pvalue"] == 1.0


def test_strategy_specs_parse() -> None:
    s = StrategySpec.parse("neo:c=1,noise_floor=0.02", {"c": 0.01})
    assert (s.label, s.name, s.params) == (
        "neo:c=1,noise_floor=0.02",
        "neo",
        {"c": 1, "noise_floor": 0.02},
    )
    assert StrategySpec.parse("random").params == {}
    with pytest.raises(ValueError, match="expected key=value"):
        StrategySpec.parse("neo:c")


def _regret_by_hand(data: ExperimentData, specs: tuple[StrategySpec, ...]) -> dict[str, Any]:
    """Each strategy's trials on every test room, and the regret they give, in plain Python."""
    job = TrialsJob(
        batch=0, room_ids=data.test_ids, banks=data.bank, grids=(), room_names=data.test_names,
        R=data.R, recommender=CONFIG, strategies=specs, trials=20, seed=0, outcomes="bank",
        machine_docs=(), settings=data.params.sim,
    )  # fmt: skip
    res = trials_task(job)
    out: dict[str, Any] = {}
    for s, spec in enumerate(specs):
        finals, found = [], 0
        for a in range(len(data.test_ids)):
            means = [sum(runs) / len(runs) for runs in data.bank[a].tolist()]
            cov_o = max(means)
            covs, arms = res.coverage[a, s].tolist(), res.arms[a, s].tolist()
            for c, m in zip(covs, arms, strict=True):  # each outcome: a stored run of its machine
                assert c in data.bank[a, m].tolist()
            finals.append(sum((cov_o - c) / cov_o for c in covs) / len(covs))
            found += arms[-1] == means.index(cov_o)
        mean = sum(finals) / len(finals)
        var = sum((f - mean) ** 2 for f in finals) / (len(finals) - 1)
        out[spec.label] = {"final": mean, "stderr": (var / len(finals)) ** 0.5, "found": found}
    return out


def _pulls(coverage: Any, arms: Any) -> dict[int, list[float]]:
    """Each machine's coverages in the order its pulls came."""
    out: dict[int, list[float]] = {}
    for c, m in zip(coverage.tolist(), arms.tolist(), strict=True):
        out.setdefault(m, []).append(c)
    return out


@pytest.mark.parametrize("outcomes", ["bank", "simulate"])
def test_strategies_see_the_same_run_at_the_same_pull_of_a_machine(
    built: str, outcomes: str
) -> None:
    engine = create_db_engine(built)
    data = load_experiment_data(engine)
    grids = room_grids(engine, data.test_ids[:2]) if outcomes == "simulate" else {}
    engine.dispose()
    specs = tuple(StrategySpec.parse(n) for n in ("random", "ucb", "neo"))
    trials = 12 if outcomes == "simulate" else 40
    job = TrialsJob(
        batch=0, room_ids=data.test_ids[:2], banks=data.bank[:2],
        grids=tuple(grids[r] for r in data.test_ids[:2]) if grids else (),
        room_names=data.test_names[:2], R=data.R, recommender=CONFIG, strategies=specs,
        trials=trials, seed=0, outcomes=outcomes,  # type: ignore[arg-type]
        machine_docs=data.machine_docs, settings=data.params.sim,
    )  # fmt: skip
    res = trials_task(job)
    shared = 0
    for a in range(2):
        first = _pulls(res.coverage[a, 0], res.arms[a, 0])
        for s in range(1, len(specs)):
            other = _pulls(res.coverage[a, s], res.arms[a, s])
            for m in set(first) & set(other):
                n = min(len(first[m]), len(other[m]))
                assert first[m][:n] == other[m][:n], (a, s, m)
                shared += n
    assert shared > 0  # the strategies did pull some machine alike
    runs = [c for m, cs in _pulls(res.coverage[0, 0], res.arms[0, 0]).items() for c in cs]
    assert len(set(runs)) > 1  # and the pulls are draws, not one value


def test_evaluate_bank_outcomes(built: str) -> None:
    res = run(built)
    assert res["trials"] == 20
    assert res["rooms"] == 6
    assert set(res["strategies"]) == set(FOUR)
    engine = create_db_engine(built)
    data = load_experiment_data(engine)
    engine.dispose()
    by_hand = _regret_by_hand(data, tuple(StrategySpec.parse(n) for n in FOUR))
    for name, s in res["strategies"].items():
        assert len(s["curve"]) == 20
        assert s["final_regret"] == pytest.approx(by_hand[name]["final"], rel=1e-12, abs=1e-15)
        assert s["curve"][-1] == pytest.approx(by_hand[name]["final"], abs=1e-6)  # rounded to 6
        assert s["stderr"] == pytest.approx(by_hand[name]["stderr"], rel=1e-9, abs=1e-15)
        assert s["found_best_rooms"] == by_hand[name]["found"]
    assert {t["strategy"] for t in res["table"]} == set(FOUR)
    assert len(res["paired_tests"]) == 6
    assert res["settings"]["outcomes"] == "bank"
    assert res["settings"]["recommender"] == CONFIG.model_dump(mode="json")
    assert res["strategies"]["neo"]["params"] == {"c": 0.01, "noise_floor": 0.02}
    assert res["tuning"] == {}  # the configuration's k, c and noise floor, not tuned


def test_evaluate_is_seeded_and_never_told_the_horizon(built: str) -> None:
    a, b = run(built, trials=20), run(built, trials=20)
    assert a["strategies"] == b["strategies"]
    short = run(built, trials=8)
    for name in FOUR:  # the first trials of a longer run are the shorter run: no horizon known
        np.testing.assert_allclose(
            short["strategies"][name]["curve"], a["strategies"][name]["curve"][:8]
        )
    other = run(built, trials=20, seed=1)
    assert other["strategies"]["random"]["curve"] != a["strategies"]["random"]["curve"]


def test_evaluate_with_fresh_simulations(built: str) -> None:
    res = run(built, outcomes="simulate", trials=6, strategies=("neo", "random"))
    assert res["settings"]["outcomes"] == "simulate"
    assert all(len(s["curve"]) == 6 for s in res["strategies"].values())


def test_evaluate_tunes_k_and_c_on_training_rooms(built: str) -> None:
    res = run(built, tune=True, trials=10, strategies=("neo",), tune_rooms=6, tune_runs=3)
    tuning = res["tuning"]["tuning"]
    chosen = res["settings"]["recommender"]
    assert (chosen["k"], chosen["c"]) == (tuning["chosen_k"], tuning["chosen_c"])
    assert chosen["noise_floor"] == res["tuning"]["noise"]["variance"]
    table = tuning["final_regret"]
    assert set(table) == {"5", "10", "15", "20", "30"}  # k below the 34 training rooms left
    best = table[str(tuning["chosen_k"])][repr(tuning["chosen_c"])]
    assert best == min(v for row in table.values() for v in row.values())
    assert res["tuning"]["noise"]["rooms"] == 6
    assert res["tuning"]["noise"]["runs"] == 3
    assert "best_k_by_rmse" in res["tuning"]["knn_loo"]


def test_evaluate_command(built: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, plot = tmp_path / "r.json", tmp_path / "r.png"
    argv = ["evaluate", "--db", built, "--strategies", "random;neo;neo:c=1", "--trials", "12",
            "--test-rooms", "4", "--k", "5", "--c", "0.01", "--min-overlap", "3", "--workers",
            "1", "--quiet",
            "--json", str(out), "--plot", str(plot)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| neo:c=1 |" in printed
    assert "| strategy | regret | s.e. |" in printed
    doc = json.loads(out.read_text())
    assert {"trials", "rooms", "strategies", "settings"} <= doc.keys()
    assert {"final_regret", "stderr", "curve"} <= doc["strategies"]["neo"].keys()
    assert doc["rooms"] == 4
    assert doc["strategies"]["neo:c=1"]["params"]["c"] == 1
    assert plot.stat().st_size > 10_000


def test_evaluate_refuses_an_empty_database(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"sqlite:///{tmp_path / 'empty.db'}"
    assert main(["db", "upgrade", "--db", url]) == 0
    assert main(["evaluate", "--db", url, "--quiet"]) == 2
    assert "no build" in capsys.readouterr().err


def test_fleet_learning_runs_both_arms_on_the_same_rooms(built: str) -> None:
    from fleetrec.experiment.fleet_learning import fleet_learning

    engine = create_db_engine(built)
    data = load_experiment_data(engine)
    engine.dispose()

    def at(join_min: int) -> RecommenderConfig:
        return RecommenderConfig(**{**CONFIG.model_dump(), "fleet_join_min": join_min})

    never = fleet_learning(data, at(999), trials=15, progress=False)
    assert never["joined"] == 0
    # nobody joins: the learning arm is the fixed arm, room for room
    assert never["arms"]["learning"]["curve"] == never["arms"]["fixed"]["curve"]
    assert never["ratio"] == 1.0
    always = fleet_learning(data, at(1), trials=15, oracle=True, progress=False)
    assert always["joined"] == data.bank.shape[0]
    assert always["arms"]["fixed"]["curve"] == never["arms"]["fixed"]["curve"]
    assert set(always["by_half"]) == {"first_half", "second_half"}
    assert set(always["arms"]) == {"fixed", "learning", "oracle"}
    second = always["by_half"]["second_half"]
    assert always["ratio"] == pytest.approx(second["learning"] / second["fixed"])
    assert 0 <= always["p"] <= 1
    assert always["settings"]["recommender"]["fleet_join_min"] == 1


def test_fleet_learning_with_maps_brings_a_joined_rooms_features(
    built: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import fleetrec.experiment.fleet_learning as fl

    engine = create_db_engine(built)
    data = load_experiment_data(engine)
    engine.dispose()
    assert data.train_features is not None
    seen: list[tuple[int, int]] = []
    from recommend import build_strategy as real_build

    def spy(name: str, config: RecommenderConfig, predictor: Any) -> Any:
        features = predictor.room_features
        seen.append((predictor.ratings.shape[0], -1 if features is None else features.shape[0]))
        return real_build(name, config, predictor)

    monkeypatch.setattr(fl, "build_strategy", spy)
    config = {**CONFIG.model_dump(), "fleet_join_min": 1}
    mapped = fl.fleet_learning(
        data, RecommenderConfig(**{**config, "strategy": "neo-map"}), trials=12, oracle=True,
        progress=False,
    )  # fmt: skip
    assert mapped["joined"] >= 1
    assert all(rows == features for rows, features in seen)  # every row of R has its map
    assert max(rows for rows, _ in seen) > data.R.shape[0]  # and rooms did join
    per_room = mapped["per_room"]
    assert per_room["names"] == list(data.test_names)
    assert len(per_room["final"]["learning"]) == len(data.test_names)
    half = len(data.test_names) // 2
    for arm in ("fixed", "learning", "oracle"):
        assert np.mean(per_room["final"][arm][:half]) == pytest.approx(
            mapped["by_half"]["first_half"][arm], abs=1e-6
        )
    plain = fl.fleet_learning(
        data, RecommenderConfig(**{**config, "strategy": "neo"}), trials=12, oracle=True,
        progress=False,
    )  # fmt: skip
    both = fl.paired_runs(plain, mapped)
    assert (both["early"]["a"], both["early"]["b"]) == ("neo", "neo-map")
    finals = np.asarray(plain["per_room"]["final"]["learning"])
    assert both["final"]["mean_difference"] == pytest.approx(
        finals.mean() - np.mean(mapped["per_room"]["final"]["learning"]), abs=1e-6
    )
    with pytest.raises(ValueError, match="same rooms"):
        fl.paired_runs(plain, {**mapped, "trials": 13})


def test_evaluate_tunes_neo_map_on_training_rooms_only(built: str) -> None:
    res = run(built, tune_map=True, trials=12, strategies=("neo", "neo-map"), test_rooms=2)
    mt = res["tuning"]["map_tuning"]
    chosen = res["settings"]["recommender"]
    assert {k: chosen[k] for k in MAP_PARAMS} == mt["chosen"]
    assert (chosen["k"], chosen["c"]) == (CONFIG.k, CONFIG.c)  # --tune-map alone: k, c kept
    assert mt["rooms"] == 6  # the held-out training rooms, not the test rooms
    points = mt["points"]
    assert points[0]["label"] == "neo"
    assert points[0]["score"] == pytest.approx(1.0)
    best = min(p["score"] for p in points[1:])
    assert next(p["params"] for p in points if p["score"] == best) == mt["chosen"]
    assert len(points) == len(map_grid())  # neo and every point of the grid
    assert res["strategies"]["neo-map"]["params"]["map_k"] == mt["chosen"]["map_k"]
    early = res["paired_tests_early"]
    assert early["trial"] == 10
    assert [(t["a"], t["b"]) for t in early["tests"]] == [("neo", "neo-map")]


def test_ratio_score_and_grid() -> None:
    grid = {"map_weight": (0.5,), "map_gate": (4.0,), "map_k": (10, 20), "map_trust": (2.0,),
            "map_evidence": (1e6,)}  # fmt: skip
    specs = map_grid(grid)
    assert [s.label for s in specs] == [
        "neo", "weight=0.5,gate=4,k=10,trust=2,evidence=1e+06",
        "weight=0.5,gate=4,k=20,trust=2,evidence=1e+06",
    ]  # fmt: skip
    assert specs[1].params == {"map_weight": 0.5, "map_gate": 4.0, "map_k": 10, "map_trust": 2.0,
                               "map_evidence": 1e6}  # fmt: skip
    curves = np.ones((2, 3, 20))
    curves[:, 1, 9] = 0.5  # half Neo's regret at trial 10, equal at the last
    curves[:, 2, :] = 2.0
    np.testing.assert_allclose(ratio_score(curves, 20), [1.0, 0.75, 2.0])
    with pytest.raises(ValueError, match="at least one"):
        map_grid({**grid, "map_k": ()})
    with pytest.raises(ValueError, match="at least one"):
        map_grid({k: v for k, v in grid.items() if k != "map_trust"})
