"""``fleetrec demo``: the main job (see ``fleetrec.demo``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from fleetrec.options import (
    add_recommender_options,
    add_sim_settings,
    recommender_from,
    sim_settings_from,
)


def _demo(args: argparse.Namespace) -> int:
    from fleetrec.demo import print_table, run_demo

    config = recommender_from(args)
    summary = run_demo(
        Path(args.out), robots=args.robots, trials=args.trials, bank_runs=args.bank_runs,
        seed=args.seed, sim=sim_settings_from(args), workers=args.workers, recommender=config,
    )  # fmt: skip
    print_table(summary)
    print(f"\nwrote {summary['plot']}, {summary['picture']} and {Path(args.out) / 'demo.json'} "
          f"in {summary['seconds']:.0f} s")  # fmt: skip
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``demo``."""
    p = sub.add_parser(
        "demo", help="the main job: a small database, the server, a fleet over HTTP, regret"
    )
    p.add_argument(
        "--out", default="fleetrec-out", metavar="DIR", help="output folder (default: fleetrec-out)"
    )
    p.add_argument("--robots", type=int, default=16, help="rooms, one robot each (default: 16)")
    p.add_argument("--trials", type=int, default=50, help="trials per robot (default: 50)")
    p.add_argument(
        "--bank-runs", type=int, default=5, help="runs of each machine per room (default: 5)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    p.add_argument("--workers", type=int, help="simulation processes (default: all cores)")
    add_sim_settings(p)
    add_recommender_options(p)
    p.set_defaults(run=_demo)
