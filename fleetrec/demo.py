"""The main job, end to end on one machine: a small database, the server, a fleet over HTTP.

1. build a small library and rating matrix on SQLite (the same build as ``fleetrec build``);
2. start the fleet server in this process, on loopback;
3. run a fleet of robots over HTTP once per strategy, on the build's test rooms (one robot each),
   each robot simulating its runs and reporting them; the build ran every library machine a few
   times in each of those rooms (the test bank), which gives each room's best machine and so its
   regret, exactly as ``fleetrec evaluate`` computes it on the same database;
4. print the regret table, and write the regret plot and a picture of a run.

The server runs the one recommender configuration (``RecommenderConfig``) given, so
``fleetrec evaluate --db DIR/demo.db --outcomes simulate --trials T`` with the same
configuration measures offline what the demo measured over HTTP.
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
from fleetrec.build.tasks import room_generator_seed
from fleetrec.experiment.data import load_experiment_data
from fleetrec.experiment.plot import LABELS, plot_regret
from fleetrec.experiment.stats import accumulated, curve_summary, fractional_regret
from fleetrec.live import InProcessServer
from fleetrec.pictures import draw_pictures_at
from formats import Machine
from recommend import RecommenderConfig
from robot_client import FleetResult, SimPool, generated_rooms, run_fleet
from server import Settings, create_app
from server.db import create_db_engine, upgrade
from server.services import create_token
from simulator import SimSettings, load_room, render_run, simulate

STRATEGIES = ("neo", "neo-map", "recommender", "ucb", "random")


def demo_build_params(sim: SimSettings, seed: int, robots: int, bank_runs: int) -> BuildParams:
    """A database small enough for a couple of minutes: 300 training rooms, 40 machines, and
    one test room (with its bank) per robot."""
    return BuildParams(train_rooms=300, library_rooms=40, candidates=100, test_rooms=robots,
                       bank_runs=bank_runs, seed=seed, sim=sim)  # fmt: skip


def _summary(
    results: dict[str, FleetResult], trials: int, cov_o: np.ndarray, config: RecommenderConfig
) -> dict[str, Any]:
    """Regret of each fleet against the test bank's best machine, as ``evaluate`` reckons it."""
    out: dict[str, Any] = {"trials": trials, "rooms": 0, "strategies": {},
                           "settings": {"recommender": config.model_dump(mode="json")}}  # fmt: skip
    for name, res in results.items():
        done = [(i, r.coverages) for i, r in enumerate(res.rooms) if len(r.coverages) == trials]
        coverage = np.array([c for _, c in done])
        best = cov_o[[i for i, _ in done]]
        out["rooms"] = int(coverage.shape[0])
        out["strategies"][name] = curve_summary(
            accumulated(fractional_regret(best[:, None], coverage))
        )
    return out


def run_demo(
    out: Path, *, robots: int = 16, trials: int = 50, bank_runs: int = 5, seed: int = 0,
    sim: SimSettings | None = None, workers: int | None = None, build: BuildParams | None = None,
    recommender: RecommenderConfig | None = None,
) -> dict[str, Any]:  # fmt: skip
    """The whole demo; returns its summary (also written to ``out/demo.json``)."""
    sim = sim or SimSettings()
    config = recommender or RecommenderConfig()
    params = build or demo_build_params(sim, seed, robots, bank_runs)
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
    cov_o = load_experiment_data(engine).cov_o
    engine.dispose()
    build_s = time.perf_counter() - t0
    test_seed = room_generator_seed(params.seed, "test")  # the build's test rooms' grids
    rooms = {s: generated_rooms(params.test_rooms, seed=test_seed, prefix=f"demo-{s}")
             for s in STRATEGIES}  # fmt: skip
    results: dict[str, FleetResult] = {}
    app = create_app(Settings(database_url=url, recommender=config))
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
                            state_dir=out / "fleet" / name, seed=seed,
                            on_trial=lambda *_: bar.update(),
                        )  # fmt: skip

        asyncio.run(fleets())
    draw_pictures_at(url, sim=sim, seed=seed)  # the console's maps of the fleet's rooms
    summary = _summary(results, trials, cov_o, config)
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

    from server.db import Machine as MachineRow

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
    width = max((len(LABELS.get(name, name)) for name, _ in rows), default=0)
    for name, s in rows:
        print(f"  {LABELS.get(name, name):<{width}} {s['final_regret']:6.3f} ({s['stderr']:.3f})",
              file=out)  # fmt: skip
