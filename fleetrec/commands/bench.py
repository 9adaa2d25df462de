"""``fleetrec bench ...``: benchmarks that print figures (JSON with ``--json``)."""

from __future__ import annotations

import argparse
import json


def _sim(args: argparse.Namespace) -> int:
    from fleetrec.bench_sim import bench_sim

    out = bench_sim(repeats=args.repeats, parallel_runs=args.parallel_runs)
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{out['ms_per_run']:.3f} ms per 10-minute run (median of {out['runs']}), "
            f"{out['ticks_per_s']:.3g} ticks/s, {out['runs_per_s_all_cores']:.0f} runs/s on "
            f"{out['cores']} cores, compile {out['compile_s']:.2f} s"
        )
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``bench`` group."""
    group = sub.add_parser("bench", help="benchmarks")
    bs = group.add_subparsers(dest="bench_command", required=True, metavar="TARGET")
    p = bs.add_parser("sim", help="simulator speed: a standard 300x180 room, 20 machines, 10 min")
    p.add_argument("--repeats", type=int, default=5, help="runs per machine (default: 5)")
    p.add_argument(
        "--parallel-runs", type=int, default=400, help="runs for the all-cores rate (default: 400)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=_sim)
