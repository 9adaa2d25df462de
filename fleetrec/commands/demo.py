"""``fleetrec demo``: the main job (see ``fleetrec.demo``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from fleetrec.commands.config import (
    recommender_from,
    recommender_options,
    sim_options,
    sim_settings_from,
)
from fleetrec.options import Commands, out_dir, port, positive_int, shared

if TYPE_CHECKING:
    from server import Settings


def _demo(args: argparse.Namespace, settings: Settings) -> int:
    from fleetrec.demo import print_table, run_demo

    config = recommender_from(args, settings.recommender)
    summary = run_demo(
        Path(args.out), robots=args.robots, trials=args.trials, bank_runs=args.bank_runs,
        seed=args.seed, sim=sim_settings_from(args), workers=args.workers, recommender=config,
    )  # fmt: skip
    print_table(summary)
    print(f"\nwrote {summary['plot']}, {summary['picture']} and {Path(args.out) / 'demo.json'} "
          f"in {summary['seconds']:.0f} s")  # fmt: skip
    if args.serve:
        from fleetrec.demo import serve_console

        serve_console(Path(args.out) / "demo.db", args.port)
    return 0


def register(sub: Commands) -> None:
    """Add ``demo``."""
    p = sub.add_parser(
        "demo", help="the main job: a small database, the server, a fleet over HTTP, regret",
        parents=[*shared("seed", "workers"), sim_options(), recommender_options()],
    )  # fmt: skip
    p.add_argument("--out", default="fleetrec-out", metavar="DIR", type=out_dir,
                   help="output folder")  # fmt: skip
    p.add_argument("--robots", type=positive_int, default=16, help="rooms, one robot each")
    p.add_argument("--trials", type=positive_int, default=50, help="trials per robot")
    p.add_argument("--bank-runs", type=positive_int, default=5,
                   help="runs of each machine per room")  # fmt: skip
    p.add_argument(
        "--serve", action="store_true",
        help="keep the server (and its operators' console) up after the table, until Ctrl-C",
    )  # fmt: skip
    p.add_argument("--port", type=port, default=8000, help="port of --serve")
    p.set_defaults(run=_demo, with_settings=True)
