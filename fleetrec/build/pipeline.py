"""The build, phase by phase: rooms, library, matrix, test bank. Resumable at any batch.

Ids are fixed by the parameters, not by the order work finishes in: training room i has id i + 1,
test room j has id train_rooms + j + 1, library machine l (won on training room l) has id l + 1.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from sqlalchemy import Engine
from tqdm import tqdm

from fleetrec.build import store
from fleetrec.build.executor import Executor
from fleetrec.build.params import BuildParams
from fleetrec.build.tasks import (
    GeneratedRoom,
    LibraryJob,
    LibraryResult,
    RoomsJob,
    RunsJob,
    RunsResult,
    describe_room,
    library_task,
    rooms_task,
    runs_task,
)
from server.db.models import BankRun, Machine, Rating, Room
from simulator.sources import folder_rooms, load_room

ROOMS_PER_BATCH = 25
MATRIX_ROOMS_PER_BATCH = 10
BANK_ROOMS_PER_BATCH = 1
IMPORTS_PER_BATCH = 8

OnCommit = Callable[[str, int], None]
J = TypeVar("J")
R = TypeVar("R")


@dataclass
class PhaseReport:
    """What one phase did in this invocation."""

    phase: str
    unit: str = "run"
    batches: int = 0
    resumed: int = 0
    runs: int = 0
    seconds: float = 0.0

    def record(self) -> dict[str, Any]:
        """JSON-ready figures."""
        rate = self.runs / self.seconds if self.seconds > 0 else 0.0
        return {
            "phase": self.phase,
            "unit": self.unit,
            "batches": self.batches,
            "batches_already_done": self.resumed,
            "runs": self.runs,
            "seconds": round(self.seconds, 3),
            "runs_per_s": round(rate, 1),  # rooms per second for the rooms phases
        }


@dataclass
class BuildReport:
    """Every phase's report, and whether this was a resumption."""

    resumed: bool
    phases: list[PhaseReport] = field(default_factory=list)

    def record(self) -> dict[str, Any]:
        """JSON-ready figures."""
        return {
            "resumed": self.resumed,
            "seconds": round(sum(p.seconds for p in self.phases), 3),
            "phases": [p.record() for p in self.phases],
        }


def test_room_id(params: BuildParams, j: int) -> int:
    """Id of test room j."""
    return params.train_rooms + j + 1


def _room_row(
    split: str, room_id: int, origin: str, r: GeneratedRoom, cell_m: float
) -> dict[str, Any]:
    return {
        "id": room_id, "name": r.name, "split": split, "origin": origin, "rows": r.rows,
        "cols": r.cols, "cell_m": cell_m, "floor_cells": r.floor_cells, "grid": r.data,
        "meta": r.meta,
    }  # fmt: skip


class _Phase:
    """Runs one phase's batches and commits each result with its ledger row."""

    def __init__(
        self,
        engine: Engine,
        name: str,
        unit_runs: Sequence[int],
        progress: bool,
        on_commit: OnCommit | None,
        unit: str = "run",
    ) -> None:
        self.engine, self.on_commit = engine, on_commit
        self.done = store.done_batches(engine, name)
        self.report = PhaseReport(name, unit=unit, resumed=len(self.done))
        self.unit_runs = unit_runs
        total = int(sum(unit_runs))
        initial = int(sum(unit_runs[b] for b in self.done if b < len(unit_runs)))
        self.bar = tqdm(total=total, initial=initial, desc=f"{name:<11}", unit=unit,
                        disable=not progress, smoothing=0.05, dynamic_ncols=True)  # fmt: skip
        self.t0 = time.perf_counter()

    def todo(self) -> list[int]:
        return [b for b in range(len(self.unit_runs)) if b not in self.done]

    def run(self, executor: Executor, fn: Callable[[J], R], jobs: list[J]) -> Iterator[R]:
        yield from executor.imap_unordered(fn, jobs)

    def commit(self, batch: int, rows: dict[type[Any], list[dict[str, Any]]]) -> None:
        runs = self.unit_runs[batch]
        store.commit_batch(
            self.engine, self.report.phase, batch, rows, runs, time.perf_counter() - self.t0
        )
        self.report.batches += 1
        self.report.runs += runs
        self.bar.update(runs)
        if self.on_commit is not None:
            self.on_commit(self.report.phase, batch)

    def close(self) -> PhaseReport:
        self.report.seconds = time.perf_counter() - self.t0
        self.bar.close()
        return self.report


def _chunks(n: int, size: int) -> list[range]:
    return [range(i, min(n, i + size)) for i in range(0, n, size)]


def room_id(params: BuildParams, split: str, index: int) -> int:
    """Id of room ``index`` of a split: training rooms first, then test rooms."""
    return index + 1 if split == "train" else test_room_id(params, index)


def _generated_rooms_phase(
    engine: Engine, params: BuildParams, ex: Executor, progress: bool, hook: OnCommit | None,
    split: str, count: int,
) -> PhaseReport:  # fmt: skip
    chunks = _chunks(count, ROOMS_PER_BATCH)
    ph = _Phase(engine, f"rooms-{split}", [len(c) for c in chunks], progress, hook, "room")
    radius2 = params.sim.radius2_cells
    jobs = [RoomsJob(b, split, params.seed, tuple(chunks[b]), radius2) for b in ph.todo()]
    for batch, made in ph.run(ex, rooms_task, jobs):
        rows = [
            _room_row(split, room_id(params, split, r.index), "generated", r, params.sim.cell_m)
            for r in made
        ]
        ph.commit(batch, {Room: rows})
    return ph.close()


def _rooms_phase(
    engine: Engine, params: BuildParams, ex: Executor, progress: bool, hook: OnCommit | None
) -> PhaseReport:
    return _generated_rooms_phase(engine, params, ex, progress, hook, "train", params.train_rooms)


def _test_rooms_phase(
    engine: Engine, params: BuildParams, ex: Executor, progress: bool, hook: OnCommit | None
) -> PhaseReport:
    if params.rooms_dir is None:
        return _generated_rooms_phase(engine, params, ex, progress, hook, "test", params.test_rooms)
    maps = folder_rooms(params.rooms_dir)[: params.test_rooms]
    chunks = _chunks(len(maps), IMPORTS_PER_BATCH)
    ph = _Phase(engine, "rooms-test", [len(c) for c in chunks], progress, hook, "room")
    for b in ph.todo():
        rows = []
        for j in chunks[b]:
            ref = maps[j]
            room = load_room(ref.path, ref.resolution_m)
            desc = describe_room(j, f"test-{ref.name}", room, params.sim.radius2_cells)
            rows.append(_room_row("test", test_room_id(params, j), "imported", desc, room.cell_m))
        ph.commit(b, {Room: rows})
    return ph.close()


def _library_phase(
    engine: Engine, params: BuildParams, ex: Executor, progress: bool, hook: OnCommit | None
) -> PhaseReport:
    ph = _Phase(engine, "library", [params.candidates] * params.library_rooms, progress, hook)
    todo = ph.todo()
    rooms = dict(store.rooms_of(engine, "train", [b + 1 for b in todo]))
    jobs = [
        LibraryJob(b, b + 1, rooms[b + 1], params.seed, params.candidates, params.sim) for b in todo
    ]
    for res in ph.run(ex, library_task, jobs):
        ph.commit(res.batch, {Machine: [_library_row(res)]})
    return ph.close()


def _library_row(res: LibraryResult) -> dict[str, Any]:
    return {
        "id": res.batch + 1, "name": f"lib-{res.batch:03d}", "doc": res.doc,
        "sha256": hashlib.sha256(res.doc.encode()).hexdigest(), "in_library": True,
        "source_room_id": res.room_id, "candidate_index": res.candidate_index,
        "library_coverage": res.coverage,
    }  # fmt: skip


def _runs_phase(
    engine: Engine, params: BuildParams, ex: Executor, progress: bool, hook: OnCommit | None,
    *, phase: str, split: str, per_batch: int, runs: int,
) -> PhaseReport:  # fmt: skip
    rooms = store.rooms_of(engine, split)
    machines = tuple(store.library_of(engine))
    chunks = _chunks(len(rooms), per_batch)
    ph = _Phase(engine, phase, [len(c) * len(machines) * runs for c in chunks], progress, hook)
    purpose = "matrix" if phase == "matrix" else "bank"
    jobs = [
        RunsJob(
            b, purpose, params.seed, tuple(rooms[i] for i in chunks[b]), machines, runs, params.sim
        )
        for b in ph.todo()
    ]
    for res in ph.run(ex, runs_task, jobs):
        ph.commit(res.batch, _matrix_rows(res) if purpose == "matrix" else _bank_rows(res))
    return ph.close()


def _matrix_rows(res: RunsResult) -> dict[type[Any], list[dict[str, Any]]]:
    mean = res.coverage.mean(axis=2)
    rows = [
        {"room_id": r, "machine_id": m, "coverage": float(mean[a, b]),
         "runs": res.coverage.shape[2], "seed": int(res.seeds[a, b, 0]),
         "settings_id": store.SETTINGS_ID, "source": "build"}
        for a, r in enumerate(res.room_ids) for b, m in enumerate(res.machine_ids)
    ]  # fmt: skip
    return {Rating: rows}


def _bank_rows(res: RunsResult) -> dict[type[Any], list[dict[str, Any]]]:
    idx = np.ndindex(res.coverage.shape)
    rows = [
        {"room_id": res.room_ids[a], "machine_id": res.machine_ids[b], "rep": k,
         "coverage": float(res.coverage[a, b, k]), "seed": int(res.seeds[a, b, k])}
        for a, b, k in idx
    ]  # fmt: skip
    return {BankRun: rows}


def run_build(
    engine: Engine,
    params: BuildParams,
    executor: Executor,
    *,
    progress: bool = True,
    on_commit: OnCommit | None = None,
) -> BuildReport:
    """Build (or resume building) the library, the matrix and the test bank into ``engine``."""
    report = BuildReport(resumed=store.ensure_build(engine, params))
    a = (engine, params, executor, progress, on_commit)
    report.phases.append(_rooms_phase(*a))
    report.phases.append(_test_rooms_phase(*a))
    report.phases.append(_library_phase(*a))
    report.phases.append(
        _runs_phase(
            *a,
            phase="matrix",
            split="train",
            per_batch=MATRIX_ROOMS_PER_BATCH,
            runs=params.rating_runs,
        )
    )
    if params.bank_runs > 0:
        report.phases.append(
            _runs_phase(
                *a,
                phase="bank",
                split="test",
                per_batch=BANK_ROOMS_PER_BATCH,
                runs=params.bank_runs,
            )
        )
    from fleetrec.build.pictures import pictures_phase  # the console's pictures (imports us)

    report.phases.append(pictures_phase(*a))
    store.mark_complete(engine)
    return report
