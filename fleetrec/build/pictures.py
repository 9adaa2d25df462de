"""The build's last phase: the console's pictures of its library machines and of its rooms.

Each library machine gets a run in the standard room and its state diagram, each training and
test room a run of its best machine (by its ratings, by its bank of runs) on its map, drawn on the
build's executor with the build's settings and seed, and stored (``fleetrec/pictures.py``; the
diagrams by ``server.draw_missing_diagrams``, in this process). What already has its picture is
not drawn again, so a resumed build draws only what is missing.
"""

from __future__ import annotations

import time

from sqlalchemy import Engine
from tqdm import tqdm

from fleetrec.build.executor import Executor
from fleetrec.build.params import BuildParams
from fleetrec.build.report import OnCommit, PhaseReport
from fleetrec.pictures import Drawn, draw_and_store, machine_pictures, room_pictures
from server import draw_missing_diagrams


def pictures_phase(
    engine: Engine, params: BuildParams, ex: Executor, progress: bool, hook: OnCommit | None
) -> PhaseReport:
    """Draw and store the pictures of the build's machines and rooms that have none."""
    t0 = time.perf_counter()
    with engine.connect() as conn:
        todo = machine_pictures(conn, seed=params.seed, library_only=True)
        todo += room_pictures(conn, seed=params.seed, splits=("train", "test"))
    report = PhaseReport("pictures", unit="picture")
    bar = tqdm(total=len(todo), desc=f"{'pictures':<11}", unit="picture",
               disable=not progress, smoothing=0.05, dynamic_ncols=True)  # fmt: skip

    def stored(batch: int, drawn: list[Drawn]) -> None:
        report.batches += 1
        report.runs += len(drawn)
        bar.update(len(drawn))
        if hook is not None:
            hook(report.phase, batch)

    try:
        draw_and_store(engine, todo, params.sim, ex, stored)
        report.runs += draw_missing_diagrams(engine, library_only=True)
    finally:
        bar.close()
    report.seconds = time.perf_counter() - t0
    return report
