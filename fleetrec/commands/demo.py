"""``fleetrec demo``: the main job. For now: a room, random machines, their runs, a picture."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tqdm import tqdm

from fleetrec.options import add_sim_settings, sim_settings_from
from simulator.randmachine import random_machines
from simulator.render import render_run
from simulator.run import simulate


def _demo(args: argparse.Namespace) -> int:
    from simulator.roomgen import generate_room

    settings = sim_settings_from(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    room = generate_room(args.seed, 0)
    machines = random_machines(args.machines, args.seed)
    w, h = room.size_m
    floor = room.geometry(settings.radius2_cells).floor_cells
    print(f"room {room.name}: {w:.1f} m x {h:.1f} m, {floor} floor cells")
    results = []
    for i, m in enumerate(tqdm(machines, desc="simulating", unit="machine")):
        runs = [
            simulate(room, m, args.seed * 1000 + k, settings).coverage for k in range(args.runs)
        ]
        results.append({"machine": i, "states": len(m.states), "coverage": sum(runs) / len(runs)})
        m.save(out / f"machine-{i}.json")
    results.sort(key=lambda r: -float(r["coverage"]))
    print(f"{'machine':>8} {'states':>7} {'coverage':>9}")
    for r in results:
        print(f"{r['machine']:>8} {r['states']:>7} {r['coverage']:>9.3f}")
    best = machines[int(results[0]["machine"])]
    run = simulate(room, best, args.seed, settings, trajectory=True, keep_covered=True)
    picture = render_run(
        room, run, settings.radius2_cells, out / "demo-run.png",
        f"best of {len(machines)} random machines: coverage {run.coverage:.3f} "
        f"in {settings.duration_s:g} s",
    )  # fmt: skip
    room.save(out / "demo.room")
    (out / "demo.json").write_text(
        json.dumps({"room": room.name, "results": results, "settings": settings.record()}, indent=2)
    )
    print(f"wrote {picture}, {out / 'demo.json'}, the machines and the room to {out}/")
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``demo``."""
    p = sub.add_parser("demo", help="the main job: show what fleetrec does, end to end")
    p.add_argument(
        "--out", default="fleetrec-out", metavar="DIR", help="output folder (default: fleetrec-out)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    p.add_argument("--machines", type=int, default=12, help="random machines to try (default: 12)")
    p.add_argument("--runs", type=int, default=3, help="runs per machine (default: 3)")
    add_sim_settings(p)
    p.set_defaults(run=_demo)
