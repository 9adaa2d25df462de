"""The figures of docs/results/maps: regret with and without the map, and real maps with the
machine each strategy settled on (run from the repository's root).

    python scripts/make_map_results.py NAME RESULT.json [DB_URL ROOM ...]
    python scripts/make_map_results.py fleet NEO.json NEO_MAP.json
    python scripts/make_map_results.py inside DB_URL NEO.json NEO_MAP.json
    python scripts/make_map_results.py first DB_URL

NAME.png: the regret curves of ``neo`` and ``neo-map`` of an ``fleetrec evaluate`` result (its
95% bands, log trials); printed: a markdown table of regret at trials 1, 10, 30, 100 and the last,
and the paired tests. With DB_URL and test room names (``test-<map>``): NAME-rooms.png, each room
with the machine each strategy chose on its last trial run once on it, the trials replayed
exactly as the evaluation ran them (same configuration, same strategies in the same order).
``fleet``: two ``fleetrec fleet-learning --json`` results of the same rooms and seed, one per
strategy; printed: the paired tests room by room, in both arms, at the early and the last trial.
``inside``: the same two results' fixed arm (which is ``fleetrec evaluate``'s run) split by
whether the test room lies inside the database's range in feature space, by the maps' source.
``first``: the first pick's regret over the test rooms inside the range, by rule: the plain
Neo-Bandit's, neo-map's index (mu + s of its blend) and greedy (mu), and the map prior's alone.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OUT = ROOT / "docs" / "results" / "maps"
SHOWN = ("neo", "neo-map")
AT = (1, 10, 30, 100)


def table(result: dict[str, Any]) -> str:
    """Regret at some trials per strategy, and neo-map's ratio to neo with its paired tests."""
    trials = int(result["trials"])
    at = [t for t in AT if t < trials] + [trials]
    lines = ["| strategy | " + " | ".join(f"trial {t}" for t in at) + " |",
             "|---" * (len(at) + 1) + "|"]  # fmt: skip
    for name, s in result["strategies"].items():
        lines.append(f"| {name} | " + " | ".join(f"{s['curve'][t - 1]:.3f}" for t in at) + " |")
    for label, tests in (
        (f"trial {result['paired_tests_early']['trial']}", result["paired_tests_early"]["tests"]),
        (f"trial {trials}", result["paired_tests"]),
    ):
        for t in tests:
            if {t["a"], t["b"]} == set(SHOWN):
                lines.append(
                    f"\n{label}: {t['a']} / {t['b']} = {t['ratio']:.3f}, paired t p = "
                    f"{t['t_pvalue']:.2g}, Wilcoxon p = {t['wilcoxon_pvalue']:.2g}, "
                    f"{t['a']} better in {t['a_better_rooms']} of {t['rooms']} rooms, "
                    f"{t['b']} in {t['b_better_rooms']}"
                )
    return "\n".join(lines)


def plot_curves(result: dict[str, Any], path: Path, title: str) -> None:
    """neo and neo-map's accumulated regret with their 95% bands."""
    fig = Figure(figsize=(6.4, 4.0), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    for name, colour in zip(SHOWN, ("#d62728", "#1f77b4"), strict=True):
        s = result["strategies"][name]
        t = np.arange(1, len(s["curve"]) + 1)
        label = "Neo-Bandit (no map)" if name == "neo" else "neo-map (with the map)"
        ax.plot(t, s["curve"], color=colour, label=label)
        ax.fill_between(t, s["band_low"], s["band_high"], color=colour, alpha=0.2, linewidth=0)
    ax.set_xscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("average accumulated fractional regret")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, metadata={"Software": None})


def settled(
    url: str, result: dict[str, Any], names: list[str]
) -> list[tuple[Any, list[int], Any, int]]:
    """Each named test room and the machine each shown strategy chose on its last trial."""
    from sqlalchemy import create_engine

    from fleetrec.experiment.data import load_experiment_data, room_grids
    from fleetrec.experiment.trials import StrategySpec, TrialsJob, trials_task
    from recommend import RecommenderConfig
    from simulator import Room

    data = load_experiment_data(create_engine(url))
    config = RecommenderConfig(**result["settings"]["recommender"])
    specs = tuple(StrategySpec.parse(label) for label in result["strategies"])
    grids = room_grids(create_engine(url), data.test_ids)
    out: list[tuple[Any, list[int], Any, int]] = []
    for name in names:
        a = data.test_names.index(name)
        assert data.test_features is not None
        job = TrialsJob(
            batch=0, room_ids=(data.test_ids[a],), banks=data.bank[a : a + 1], grids=(),
            room_names=(name,), R=data.R, recommender=config, strategies=specs,
            trials=int(result["trials"]), seed=int(result["settings"]["seed"]), outcomes="bank",
            machine_docs=(), settings=data.params.sim, R_features=data.train_features,
            room_features=data.test_features[a : a + 1],
        )  # fmt: skip
        arms = trials_task(job).arms[0, :, -1]
        labels = list(result["strategies"])
        room = Room.from_bytes(grids[data.test_ids[a]])
        out.append((room, [int(arms[labels.index(s)]) for s in SHOWN], data, a))
    return out


def plot_rooms(url: str, result: dict[str, Any], names: list[str], path: Path) -> None:
    """Each room with each strategy's settled machine run once on it (5 minutes)."""
    from formats import Machine
    from simulator import simulate
    from simulator.render import draw_run

    rows = settled(url, result, names)
    fig = Figure(figsize=(9.0, 3.6 * len(rows)), dpi=90, layout="constrained")
    axes = fig.subplots(len(rows), 2, squeeze=False)
    for r, (room, arms, data, a) in enumerate(rows):
        truth = data.bank[a].mean(axis=1)
        for c, (name, arm) in enumerate(zip(SHOWN, arms, strict=True)):
            machine = Machine.from_json(data.machine_docs[arm])
            run = simulate(room, machine, 1, data.params.sim, trajectory=True, keep_covered=True)
            title = (
                f"{data.test_names[a][5:]}\n{name}: machine {arm}\nbank mean {truth[arm]:.3f} "
                f"(best {truth.max():.3f}); this run {run.coverage:.3f}"
            )
            draw_run(axes[r][c], room, run, data.params.sim.radius2_cells, title)
    fig.savefig(path, metadata={"Software": None})


def fleet_table(a: dict[str, Any], b: dict[str, Any]) -> str:
    """The second strategy's regret over the first's, room by room, in each arm."""
    from fleetrec.experiment.fleet_learning import paired_runs

    lines = [f"joined R: {a['joined']} and {b['joined']} of {a['rooms']} rooms",
             "| arm | trial | b / a | paired t p | Wilcoxon p | a better | b better |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for arm in ("fixed", "learning"):
        tests = paired_runs(a, b, arm)
        for when, trial in (("early", tests["early_trial"]), ("final", tests["final_trial"])):
            t = tests[when]
            lines.append(
                f"| {arm} | {trial} | {1 / t['ratio']:.3f} | {t['t_pvalue']:.2g} | "
                f"{t['wilcoxon_pvalue']:.2g} | {t['a_better_rooms']} | {t['b_better_rooms']} |"
            )
    return "\n".join(lines)


def inside_table(url: str, a: dict[str, Any], b: dict[str, Any]) -> str:
    """neo-map / neo inside the database's range, in all and by source (the name's prefix)."""
    from scipy import stats
    from sqlalchemy import create_engine

    from fleetrec.experiment.data import load_experiment_data
    from recommend._neo_map import MapPrior

    data = load_experiment_data(create_engine(url))
    assert data.train_features is not None
    assert data.test_features is not None
    if a["per_room"]["names"] != list(data.test_names):
        raise ValueError("the results are not of this database's test rooms")
    maps = MapPrior(data.train_features, data.R, int(b["settings"]["recommender"]["map_k"]))
    inside = np.array([maps.prior(f) is not None for f in data.test_features])
    source = np.array([n.removeprefix("test-").split("_")[0] for n in data.test_names])
    lines = [f"{int(inside.sum())} of {inside.size} rooms inside the range",
             "| rooms | trial | count | neo-map / neo | paired t p |",
             "|---|---|---|---|---|"]  # fmt: skip
    for when in ("early", "final"):
        x, y = (np.asarray(r["per_room"][when]["fixed"]) for r in (a, b))
        trial = a["per_room"]["early_trial"] if when == "early" else a["trials"]
        if not np.allclose(x[~inside], y[~inside]):
            lines.append(f"| outside | {trial} | differ: the gate did not fall back |  |")
        groups = [("inside", inside)] + [
            (f"inside, {s}", inside & (source == s)) for s in sorted(set(source[inside]))
        ]
        for label, sel in groups:
            p = stats.ttest_rel(x[sel], y[sel]).pvalue if sel.sum() > 1 else float("nan")
            ratio = y[sel].mean() / x[sel].mean()
            lines.append(f"| {label} | {trial} | {int(sel.sum())} | {ratio:.3f} | {p:.2g} |")
    return "\n".join(lines)


def first_picks(url: str) -> str:
    """Mean regret of the first pick (nothing measured yet) by each rule, default parameters."""
    from sqlalchemy import create_engine

    from fleetrec.experiment.data import load_experiment_data
    from fleetrec.experiment.stats import fractional_regret
    from recommend import RecommenderConfig, RoomHistory, build_strategy
    from recommend._neo_map import NeoMap

    data = load_experiment_data(create_engine(url))
    assert data.test_features is not None
    config = RecommenderConfig()
    predictor = config.predictor(data.R)
    predictor.room_features = data.train_features
    neo, neo_map = (build_strategy(n, config, predictor) for n in ("neo", "neo-map"))
    assert isinstance(neo_map, NeoMap)
    truth = data.bank.mean(axis=2)
    best = truth.max(axis=1)
    mu_n, var_n = neo.estimate(RoomHistory(data.R.shape[1]))  # type: ignore[attr-defined]
    picks: dict[str, list[float]] = {}
    for i, features in enumerate(data.test_features):
        h = RoomHistory(data.R.shape[1])
        h.features = features
        prior = neo_map.map_prior(h)
        if prior is None:
            continue
        mu, var = neo_map.estimate(h)
        rules = {"neo (mu + s)": mu_n + np.sqrt(var_n), "neo-map (mu + s)": mu + np.sqrt(var),
                 "neo-map greedy (mu)": mu, "map prior greedy": prior[0],
                 "map prior (mu + s)": prior[0] + np.sqrt(prior[1])}  # fmt: skip
        for rule, index in rules.items():
            arm = int(np.argmax(index))
            picks.setdefault(rule, []).append(float(fractional_regret(best[i], truth[i, arm])))
    n = len(next(iter(picks.values())))
    lines = [f"first pick's regret, {n} test rooms inside the range", "| rule | regret |",
             "|---|---|"]  # fmt: skip
    lines += [f"| {rule} | {np.mean(v):.4f} |" for rule, v in picks.items()]
    return "\n".join(lines)


def main() -> None:
    """Write the figures for one result."""
    if sys.argv[1] == "first":
        print(first_picks(sys.argv[2]))
        return
    if sys.argv[1] == "inside":
        a, b = (json.loads(Path(p).read_text()) for p in sys.argv[3:5])
        print(inside_table(sys.argv[2], a, b))
        return
    if sys.argv[1] == "fleet":
        a, b = (json.loads(Path(p).read_text()) for p in sys.argv[2:4])
        print(fleet_table(a, b))
        return
    name, path = sys.argv[1], Path(sys.argv[2])
    result = json.loads(path.read_text())
    title = f"{result['rooms']} test rooms ({name}), {result['trials']} trials, 95% bands"
    plot_curves(result, OUT / f"{name}.png", title)
    print(table(result))
    if len(sys.argv) > 4:
        plot_rooms(sys.argv[3], result, sys.argv[4:], OUT / f"{name}-rooms.png")


if __name__ == "__main__":
    main()
