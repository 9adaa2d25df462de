"""``fleetrec simulate`` and ``fleetrec render``: runs of one machine in one room."""

from __future__ import annotations

import argparse
import json
import statistics
from typing import TYPE_CHECKING, Any

from fleetrec.commands.config import CELL_M, sim_options, sim_settings_from
from fleetrec.options import (
    Commands,
    Parser,
    new_file,
    new_picture,
    positive_float,
    positive_int,
    shared,
)

if TYPE_CHECKING:
    from simulator import Room

ROOM_HELP = "generated:SEED:INDEX, a .room file of ours, or a PNG/PGM occupancy image"


def _room_machine() -> Parser:
    p = Parser(add_help=False)
    p.add_argument("--room", required=True, metavar="ROOM", help=ROOM_HELP)
    p.add_argument("--machine", required=True, metavar="MACHINE.json", help="state machine file")
    p.add_argument("--resolution", type=positive_float, default=CELL_M, metavar="M_PER_CELL",
                   help="metres per pixel of an image ROOM")  # fmt: skip
    return p


def room_record(room: Room) -> dict[str, Any]:
    """How a room is described in results."""
    return {"name": room.name, "origin": room.origin, "rows": room.shape[0], "cols": room.shape[1]}


def _simulate(args: argparse.Namespace) -> int:
    from formats import Machine, derive_seed
    from simulator import load_room, simulate

    settings = sim_settings_from(args)
    room = load_room(args.room, args.resolution)
    machine = Machine.load(args.machine)
    results = []
    for i in range(args.runs):
        want_trace = bool(args.trace) and i == 0
        seed = derive_seed(args.seed, "simulate", i)
        results.append(simulate(room, machine, seed, settings, trajectory=want_trace))
    if args.trace and results[0].trajectory is not None:
        names = tuple(s.name for s in machine.states)
        results[0].trajectory.write_csv(args.trace, names)
    coverages = [r.coverage for r in results]
    out = {
        "coverage": statistics.fmean(coverages),
        "coverages": coverages,
        "covered_cells": [r.covered_cells for r in results],
        "floor_cells": results[0].floor_cells,
        "seed": args.seed,
        "seeds": [r.seed for r in results],
        "runs": args.runs,
        "events": [r.events for r in results],
        "transitions": [r.transitions for r in results],
        "room": room_record(room),
        "machine": str(args.machine),
        "settings": settings.record(),
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{room.name}: coverage {out['coverage']:.4f} over {args.runs} run(s) "
            f"of {settings.duration_s:g} s ({out['floor_cells']} floor cells)"
        )
    return 0


def _render(args: argparse.Namespace) -> int:
    from formats import Machine
    from simulator import load_room, render_run, simulate

    settings = sim_settings_from(args)
    room = load_room(args.room, args.resolution)
    machine = Machine.load(args.machine)
    result = simulate(room, machine, args.seed, settings, trajectory=True, keep_covered=True)
    when = f"seed {args.seed}, {settings.duration_s:g} s"
    title = f"{room.name}, {when}: coverage {result.coverage:.3f}"
    render_run(room, result, settings.radius2_cells, args.output, title)
    print(f"wrote {args.output} (coverage {result.coverage:.4f})")
    return 0


def register(sub: Commands) -> None:
    """Add ``simulate`` and ``render``."""
    p = sub.add_parser(
        "simulate", help="run a state machine in a room and print its coverage",
        parents=[_room_machine(), *shared("seed", "json"), sim_options()],
    )  # fmt: skip
    p.add_argument("--runs", type=positive_int, default=1,
                   help='runs; run i has the seed derive_seed(SEED, "simulate", i)')  # fmt: skip
    p.add_argument("--trace", metavar="FILE.csv", type=new_file,
                   help="write the first run's t,x,y,heading,state")  # fmt: skip
    p.set_defaults(run=_simulate)

    p = sub.add_parser(
        "render", help="draw a run from above (path red -> blue in time)",
        parents=[_room_machine(), *shared("seed"), sim_options()],
    )  # fmt: skip
    p.add_argument("-o", "--output", required=True, metavar="run.png", type=new_picture,
                   help="picture to write")  # fmt: skip
    p.set_defaults(run=_render)
