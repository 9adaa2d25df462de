"""``fleetrec evaluate``: the paper's experiment on a built database."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from fleetrec.options import add_recommender_options, environment_settings, recommender_from
from server.db.engine import create_db_engine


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


def _evaluate(args: argparse.Namespace) -> int:
    from fleetrec.build.executor import make_executor
    from fleetrec.experiment.evaluate import EvaluateOptions, evaluate
    from fleetrec.experiment.plot import plot_regret, plot_tuning

    settings = environment_settings()
    opts = EvaluateOptions(
        strategies=split_strategies(args.strategies), recommender=recommender_from(args),
        trials=args.trials, test_rooms=args.test_rooms, outcomes=args.outcomes, seed=args.seed,
        tune=args.tune, tune_rooms=args.tune_rooms, tune_runs=args.tune_runs,
    )  # fmt: skip
    if opts.trials < 1:
        raise ValueError("--trials must be at least 1")
    engine = create_db_engine(str(args.db or settings.database_url))
    executor = make_executor(args.workers, args.scheduler)
    try:
        result = evaluate(engine, opts, executor, progress=not args.quiet)
    finally:
        executor.close()
        engine.dispose()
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


def _fleet_learning(args: argparse.Namespace) -> int:
    from fleetrec.experiment.data import load_experiment_data
    from fleetrec.experiment.fleet_learning import fleet_learning

    settings = environment_settings()
    config = recommender_from(args, settings.recommender)
    engine = create_db_engine(str(args.db or settings.database_url))
    try:
        data = load_experiment_data(engine, args.test_rooms)
    finally:
        engine.dispose()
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


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``evaluate`` and ``fleet-learning``."""
    from fleetrec.experiment.evaluate import DEFAULT_STRATEGIES

    p = sub.add_parser(
        "evaluate", help="run the strategies on the test rooms: regret curves, Table I"
    )
    p.add_argument(
        "--db", metavar="URL", default=None, help="database URL (default: $FLEETREC_DATABASE_URL)"
    )
    p.add_argument(
        "--strategies", default=DEFAULT_STRATEGIES, metavar="LIST",
        help="strategies, name[:key=value,...] separated by commas, or by ';' when they carry "
        f"parameters, e.g. 'neo;neo:c=1' (default: {DEFAULT_STRATEGIES})",
    )  # fmt: skip
    p.add_argument(
        "--trials",
        type=int,
        default=300,
        help="trials per room, not told to the strategies (default: 300)",
    )
    p.add_argument(
        "--test-rooms", type=int, default=None, help="use the first N test rooms (default: all)"
    )
    p.add_argument(
        "--outcomes", choices=("bank", "simulate"), default="bank",
        help="each trial's coverage: a draw from the test bank or a new simulation (default: bank)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of choices and outcomes (default: 0)")
    p.add_argument(
        "--tune", action="store_true",
        help="choose k, c and the noise floor on held-out training rooms instead of taking the "
        "configuration's (how its defaults were chosen)",
    )  # fmt: skip
    p.add_argument(
        "--tune-rooms", type=int, default=60,
        help="with --tune: training rooms held out (default: 60)",
    )  # fmt: skip
    p.add_argument(
        "--tune-runs", type=int, default=10, help="with --tune: runs per machine (default: 10)"
    )
    p.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all cores)"
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", default=None, help="run on this Dask scheduler"
    )
    p.add_argument("--json", metavar="OUT.json", default=None, help="write the result document")
    p.add_argument("--plot", metavar="OUT.png", default=None, help="write the regret plot")
    p.add_argument(
        "--plot-tuning", metavar="OUT.png", default=None,
        help="write how k and c were chosen (RMSE and held-out regret over k)",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_recommender_options(p)
    p.set_defaults(run=_evaluate)

    p = sub.add_parser(
        "fleet-learning",
        help="regret of later rooms when the fleet's rooms join R, against a fixed R",
    )
    p.add_argument(
        "--db", metavar="URL", default=None, help="database URL (default: $FLEETREC_DATABASE_URL)"
    )
    p.add_argument("--trials", type=int, default=300, help="trials per room (default: 300)")
    p.add_argument("--test-rooms", type=int, default=None, help="the first N test rooms, in order")
    p.add_argument(
        "--oracle", action="store_true",
        help="a third arm whose rooms join R with every machine's bank mean: the most the "
        "fleet's rows could give",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the outcomes (default: 0)")
    p.add_argument("--json", metavar="OUT.json", default=None, help="write the result document")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_recommender_options(p)
    p.set_defaults(run=_fleet_learning)
