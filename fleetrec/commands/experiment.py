"""``fleetrec evaluate``: the paper's experiment on a built database."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fleetrec.commands.config import (
    database_url,
    executor_of,
    open_database,
    recommender_from,
    recommender_options,
)
from fleetrec.options import (
    Commands,
    Unset,
    UsageError,
    new_file,
    new_picture,
    positive_int,
    shared,
)

if TYPE_CHECKING:
    from recommend import RecommenderConfig
    from server import Settings


def table_markdown(result: dict[str, Any]) -> str:
    """Table I: final regret and standard error per strategy."""
    lines = [
        f"Final average accumulated fractional regret after {result['trials']} trials, "
        f"{result['rooms']} test rooms (mean, standard error):",
        "",
        "| strategy | regret | s.e. |",
        "| --- | --- | --- |",
    ]
    lines += [
        f"| {r['strategy']} | {r['final_regret']:.3f} | {r['stderr']:.4f} |"
        for r in result["table"]
    ]
    return "\n".join(lines)


def split_strategies(text: str) -> tuple[str, ...]:
    """Strategies separated by ';' when any carries parameters, else by ','."""
    sep = ";" if ";" in text else ","
    return tuple(s.strip() for s in text.split(sep) if s.strip())


def checked_strategies(text: str, config: RecommenderConfig) -> tuple[str, ...]:
    """The strategies of ``--strategies``, each known and its parameters ones it takes."""
    from fleetrec.experiment.trials import StrategySpec

    strategies = split_strategies(text)
    if not strategies:
        raise UsageError("--strategies: no strategy given")
    for item in strategies:
        try:
            spec = StrategySpec.parse(item)
            config.params_for(spec.name, spec.params)  # an unknown name: a ValueError first
            config.check_overrides(spec.name, spec.params)
        except ValueError as exc:
            raise UsageError(f"--strategies: {exc}") from None
    return strategies


def _evaluate(args: argparse.Namespace, settings: Settings) -> int:
    from fleetrec.experiment.evaluate import EvaluateOptions, evaluate
    from fleetrec.experiment.plot import plot_regret, plot_tuning

    config = recommender_from(args, settings.recommender)
    opts = EvaluateOptions(
        strategies=checked_strategies(args.strategies, config), recommender=config,
        trials=args.trials,
        test_rooms=args.test_rooms, outcomes=args.outcomes, seed=args.seed, tune=args.tune,
        tune_rooms=args.tune_rooms, tune_runs=args.tune_runs, tune_map=args.tune_map,
    )  # fmt: skip
    with open_database(database_url(args, settings)) as engine, executor_of(args) as executor:
        result = evaluate(engine, opts, executor, progress=not args.quiet)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    if args.plot:
        plot_regret(result, args.plot)
    if args.plot_tuning:
        plot_tuning(result, args.plot_tuning)
    print(table_markdown(result))
    s = result["settings"]
    r = s["recommender"]
    print(f"\nk = {r['k']}, c = {r['c']}, outcomes from {s['outcomes']}; {result['seconds']:.1f} s")
    return 0


def _fleet_learning(args: argparse.Namespace, settings: Settings) -> int:
    from fleetrec.experiment.data import load_experiment_data
    from fleetrec.experiment.fleet_learning import fleet_learning

    config = recommender_from(args, settings.recommender)
    with open_database(database_url(args, settings)) as engine:
        data = load_experiment_data(engine, args.test_rooms)
    result = fleet_learning(
        data, config, trials=args.trials, seed=args.seed, oracle=args.oracle,
        progress=not args.quiet,
    )  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    h = result["by_half"]
    print(f"{result['joined']} of {result['rooms']} rooms joined R")
    arms = list(result["arms"])
    print(f"{'rooms':<14}" + "".join(f"{a:>12}" for a in arms))
    for half in ("first_half", "second_half"):
        print(f"{half:<14}" + "".join(f"{h[half][a]:>12.4f}" for a in arms))
    print(f"second half: learning / fixed = {result['ratio']:.3f}, paired t p = {result['p']:.2g}")
    return 0


def _results(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=positive_int, default=300,
                   help="trials per room")  # fmt: skip
    p.add_argument("--test-rooms", type=positive_int, metavar="N", default=Unset("all"),
                   help="use the first N test rooms")  # fmt: skip
    p.add_argument("--json", metavar="OUT.json", type=new_file, default=None,
                   help="write the result document")  # fmt: skip


def register(sub: Commands) -> None:
    """Add ``evaluate`` and ``fleet-learning``."""
    from fleetrec.experiment import DEFAULT_STRATEGIES

    p = sub.add_parser(
        "evaluate", help="run the strategies on the test rooms: regret curves, Table I",
        parents=[*shared("db", "seed", "workers", "scheduler", "quiet"), recommender_options()],
    )  # fmt: skip
    p.add_argument(
        "--strategies", default=DEFAULT_STRATEGIES, metavar="LIST",
        help="strategies, name[:key=value,...] separated by commas, or by ';' when they carry "
        "parameters, e.g. 'neo;neo:c=1'",
    )  # fmt: skip
    _results(p)
    p.add_argument(
        "--outcomes", choices=("bank", "simulate"), default="bank",
        help="each trial's coverage: a draw from the test bank or a new simulation",
    )  # fmt: skip
    p.add_argument(
        "--tune", action="store_true",
        help="choose k, c and the noise floor on held-out training rooms instead of taking the "
        "configuration's (how its defaults were chosen)",
    )  # fmt: skip
    p.add_argument(
        "--tune-map", action="store_true",
        help="choose neo-map's map_weight, map_gate, map_k, map_trust and map_evidence on the "
        "held-out training rooms (how their defaults were chosen)",
    )  # fmt: skip
    p.add_argument("--tune-rooms", type=positive_int, default=60,
                   help="with --tune or --tune-map: training rooms held out")  # fmt: skip
    p.add_argument("--tune-runs", type=positive_int, default=10,
                   help="with --tune or --tune-map: runs per machine")  # fmt: skip
    p.add_argument("--plot", metavar="OUT.png", type=new_picture, default=None,
                   help="write the regret plot")  # fmt: skip
    p.add_argument(
        "--plot-tuning", metavar="OUT.png", type=new_picture, default=None,
        help="write how k and c were chosen (RMSE and held-out regret over k)",
    )  # fmt: skip
    p.set_defaults(run=_evaluate, with_settings=True)

    p = sub.add_parser(
        "fleet-learning",
        help="regret of later rooms when the fleet's rooms join R, against a fixed R",
        parents=[*shared("db", "seed", "quiet"), recommender_options()],
    )  # fmt: skip
    _results(p)
    p.add_argument(
        "--oracle", action="store_true",
        help="a third arm whose rooms join R with every machine's bank mean: the most the "
        "fleet's rows could give",
    )  # fmt: skip
    p.set_defaults(run=_fleet_learning, with_settings=True)
