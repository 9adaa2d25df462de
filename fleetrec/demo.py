"""The main job, end to end on one machine: a small database, the server, a fleet over HTTP.

1. build a small library and rating matrix on SQLite (the same build as ``fleetrec build``);
2. start the fleet server in this process, on loopback;
3. run a fleet of robots over HTTP once per strategy, on the same generated rooms, each robot
   simulating its runs and reporting them; every library machine is also run a few times in each
   room (its bank), which gives each room's best machine and so its regret;
4. print the regret table, and write the regret plot and a picture of a run.
"""

from __future__ import annotations

import asyncio
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from tqdm import tqdm

from fleetrec.build.executor import make_executor
from fleetrec.build.params import BuildParams
from fleetrec.build.pipeline import run_build
from fleetrec.experiment.plot import LABELS, plot_regret
from fleetrec.experiment.stats import curve_summary
from fleetrec.live import InProcessServer
from fleetrec.pictures import draw_pictures
from robot_client.fleet import FleetResult, generated_rooms, run_fleet
from robot_client.sim import SimPool
from server.app import create_app
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.services.tokens import create_token
from server.settings import Settings
from simulator.machine import Machine
from simulator.render import render_run
from simulator.run import simulate
from simulator.settings import SimSettings
from simulator.sources import load_room

STRATEGIES = ("neo", "recommender", "ucb", "random")


def demo_build_params(sim: SimSettings, seed: int) -> BuildParams:
    """A database small enough for a couple of minutes: 300 training rooms, 40 machines."""
    return BuildParams(train_rooms=300, library_rooms=40, candidates=100, test_rooms=0,
                       bank_runs=0, seed=seed, sim=sim)  # fmt: skip


def _summary(results: dict[str, FleetResult], trials: int) -> dict[str, Any]:
    out: dict[str, Any] = {"trials": trials, "rooms": 0, "strategies": {}}
    for name, res in results.items():
        curves = np.array([r.curve for r in res.rooms if len(r.curve) == trials])
        out["rooms"] = int(curves.shape[0])
        out["strategies"][name] = curve_summary(curves)
    return out


def run_demo(
    out: Path, *, robots: int = 16, trials: int = 50, bank_runs: int = 5, seed: int = 0,
    sim: SimSettings | None = None, workers: int | None = None, build: BuildParams | None = None,
) -> dict[str, Any]:  # fmt: skip
    """The whole demo; returns its summary (also written to ``out/demo.json``)."""
    sim = sim or SimSettings()
    params = build or demo_build_params(sim, seed)
    out.mkdir(parents=True, exist_ok=True)
    url = f"sqlite:///{out / 'demo.db'}"
    t0 = time.perf_counter()
    engine = create_db_engine(url)
    upgrade(engine)
    executor = make_executor(workers)
    print(f"1/3 building a small library and rating matrix in {out / 'demo.db'}", file=sys.stderr)
    try:
        report = run_build(engine, params, executor, progress=True)
    finally:
        executor.close()
    with engine.begin() as conn:
        operator = create_token(conn=conn, role="operator", label="demo")
    draw_pictures(engine, sim=sim)  # the console's picture of each library machine
    engine.dispose()
    build_s = time.perf_counter() - t0
    rooms = {s: generated_rooms(robots, seed=1000 + seed, prefix=f"demo-{s}") for s in STRATEGIES}
    results: dict[str, FleetResult] = {}
    app = create_app(Settings(database_url=url))
    with InProcessServer(app) as base, SimPool(sim, workers or os.cpu_count() or 1) as pool:
        print(f"2/3 fleet server on {base}; {robots} robots x {trials} trials per strategy",
              file=sys.stderr)  # fmt: skip
        print(f"    console: {base}/ui/ (log in with the operator token {operator})",
              file=sys.stderr)  # fmt: skip

        async def fleets() -> None:
            limits = httpx.Limits(max_connections=64, keepalive_expiry=30.0)
            async with httpx.AsyncClient(base_url=base, timeout=60, limits=limits) as http:
                for name in STRATEGIES:
                    with tqdm(total=robots * trials, desc=f"{name:>11}", unit="trial") as bar:
                        results[name] = await run_fleet(
                            http, operator, rooms[name], trials, sim=pool, strategy=name,
                            state_dir=out / "fleet" / name, bank_runs=bank_runs,
                            bank_dir=out / "fleet" / "banks", seed=seed,
                            on_trial=lambda *_: bar.update(),
                        )  # fmt: skip

        asyncio.run(fleets())
    summary = _summary(results, trials)
    plot = plot_regret(summary, out / "regret.png", title=(
        f"fleetrec demo: {summary['rooms']} rooms, {trials} trials each, over HTTP"))  # fmt: skip
    picture = _picture(results["neo"], rooms["neo"][0].ref, out, sim, app_db=url)
    summary.update(
        build={"seconds": round(build_s, 1), **report.record()},
        seconds=round(time.perf_counter() - t0, 1), plot=str(plot), picture=str(picture),
        rooms_detail={n: r.to_json()["rooms"] for n, r in results.items()},
    )  # fmt: skip
    (out / "demo.json").write_text(json.dumps(summary, indent=2))
    return summary


def _picture(res: FleetResult, ref: str, out: Path, sim: SimSettings, app_db: str) -> Path:
    """A run of the best machine the Neo-Bandit found in its first room."""
    from sqlalchemy import select

    from server.db.models import Machine as MachineRow

    room_out = res.rooms[0]
    engine = create_db_engine(app_db)
    with engine.connect() as conn:
        doc = conn.execute(
            select(MachineRow.doc).where(MachineRow.id == room_out.best_machine_id)
        ).scalar_one()
    engine.dispose()
    room = load_room(ref)
    run = simulate(room, Machine.from_json(doc), 1, sim, trajectory=True, keep_covered=True)
    return render_run(
        room, run, sim.radius2_cells, out / "run.png",
        f"{room_out.room_id}: machine {room_out.best_machine_id}, the Neo-Bandit's best after "
        f"{room_out.trials} trials; coverage {run.coverage:.3f} in {sim.duration_s:g} s",
    )  # fmt: skip


def serve_console(
    db: Path, port: int, out: Any = None, stop: threading.Event | None = None
) -> None:
    """Serve the demo's database on loopback until interrupted; print the console and a token."""
    url = f"sqlite:///{db}"
    engine = create_db_engine(url)
    with engine.begin() as conn:
        token = create_token(conn=conn, role="operator", label="demo console")
    engine.dispose()
    with InProcessServer(create_app(Settings(database_url=url)), port=port) as base:
        print(f"\nthe operators' console: {base}/ui/\nlog in with the operator token {token}\n"
              "(Ctrl-C stops the server)", file=out or sys.stdout, flush=True)  # fmt: skip
        try:
            while not (stop or threading.Event()).wait(1.0 if stop else 3600.0):
                pass
        except KeyboardInterrupt:
            pass


def print_table(summary: dict[str, Any], out: Any = None) -> None:
    """Final regret (standard error) per strategy, lowest first."""
    out = out or sys.stdout
    rows = sorted(summary["strategies"].items(), key=lambda kv: kv[1]["final_regret"])
    print(f"\nfinal regret after {summary['trials']} trials, {summary['rooms']} rooms "
          "(average accumulated fractional regret, standard error):", file=out)  # fmt: skip
    for name, s in rows:
        print(f"  {LABELS.get(name, name):<20} {s['final_regret']:.3f} ({s['stderr']:.3f})",
              file=out)  # fmt: skip
