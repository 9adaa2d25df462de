"""The build, phase by phase: rooms, library, matrix, test bank. Resumable at any batch.

Ids are fixed by the parameters, not by the order work finishes in: training room i has id i + 1,
test room j has id train_rooms + j + 1, library machine l (won on training room l) has id l + 1.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import Engine
from tqdm import tqdm

from fleetrec.build import store
from fleetrec.build.executor import Executor
from fleetrec.build.params import BuildParams
from fleetrec.build.pictures import pictures_phase
from fleetrec.build.report import BuildReport, OnCommit, PhaseReport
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
from server.db import BankRun, Machine, Rating, Room
from simulator import folder_rooms, load_room

ROOMS_PER_BATCH = 25
MATRIX_ROOMS_PER_BATCH = 10
BANK_ROOMS_PER_BATCH = 1
IMPORTS_PER_BATCH = 8


def room_id(params: BuildParams, split: str, index: int) -> int:
    """Id of room ``index`` of a split: training rooms first, then test rooms."""
    return index + 1 if split == "train" else params.train_rooms + index + 1


def _room_row(
    split: str, room_id: int, origin: str, r: GeneratedRoom, cell_m: float
) -> dict[str, Any]:
    return {
        "id": room_id, "name": r.name, "split": split, "origin": origin, "rows": r.rows,
        "cols": r.cols, "cell_m": cell_m, "floor_cells": r.floor_cells, "grid": r.data,
        "meta": r.meta, "features": r.features,
    }  # fmt: skip


@dataclass(frozen=True)
class _Build:
    """What every phase of one invocation works with."""

    engine: Engine
    params: BuildParams
    executor: Executor
    progress: bool
    on_commit: OnCommit | None


class _Phase:
    """Runs one phase's batches and commits each result with its ledger row."""

    def __init__(self, b: _Build, name: str, unit_runs: Sequence[int], unit: str = "run") -> None:
        self.engine, self.on_commit = b.engine, b.on_commit
        self.done = store.done_batches(b.engine, name)
        self.report = PhaseReport(name, unit=unit, resumed=len(self.done))
        self.unit_runs = unit_runs
        total = int(sum(unit_runs))
        initial = int(sum(unit_runs[i] for i in self.done if i < len(unit_runs)))
        self.bar = tqdm(total=total, initial=initial, desc=f"{name:<11}", unit=unit,
                        disable=not b.progress, smoothing=0.05, dynamic_ncols=True)  # fmt: skip
        self.t0 = time.perf_counter()

    def todo(self) -> list[int]:
        return [i for i in range(len(self.unit_runs)) if i not in self.done]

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


def _generated_rooms_phase(b: _Build, split: str, count: int) -> PhaseReport:
    params = b.params
    chunks = _chunks(count, ROOMS_PER_BATCH)
    ph = _Phase(b, f"rooms-{split}", [len(c) for c in chunks], "room")
    radius2 = params.sim.radius2_cells
    jobs = [
        RoomsJob(i, split, params.seed, tuple(chunks[i]), radius2, params.homes_share)
        for i in ph.todo()
    ]
    for batch, made in b.executor.imap_unordered(rooms_task, jobs):
        rows = [
            _room_row(split, room_id(params, split, r.index), "generated", r, params.sim.cell_m)
            for r in made
        ]
        ph.commit(batch, {Room: rows})
    return ph.close()


def _test_rooms_phase(b: _Build) -> PhaseReport:
    params = b.params
    if params.rooms_dir is None:
        return _generated_rooms_phase(b, "test", params.test_rooms)
    maps = folder_rooms(params.rooms_dir)[: params.test_rooms]
    chunks = _chunks(len(maps), IMPORTS_PER_BATCH)
    ph = _Phase(b, "rooms-test", [len(c) for c in chunks], "room")
    for i in ph.todo():
        rows = []
        for j in chunks[i]:
            ref = maps[j]
            room = load_room(ref.path, ref.resolution_m)
            desc = describe_room(j, f"test-{ref.name}", room, params.sim.radius2_cells)
            rows.append(
                _room_row("test", room_id(params, "test", j), "imported", desc, room.cell_m)
            )
        ph.commit(i, {Room: rows})
    return ph.close()


def _library_phase(b: _Build) -> PhaseReport:
    params = b.params
    ph = _Phase(b, "library", [params.candidates] * params.library_rooms)
    todo = ph.todo()
    rooms = dict(store.rooms_of(b.engine, "train", [i + 1 for i in todo]))
    jobs = [
        LibraryJob(i, i + 1, rooms[i + 1], params.seed, params.candidates, params.sim) for i in todo
    ]
    for res in b.executor.imap_unordered(library_task, jobs):
        ph.commit(res.batch, {Machine: [_library_row(res)]})
    return ph.close()


def _library_row(res: LibraryResult) -> dict[str, Any]:
    return {
        "id": res.batch + 1, "name": f"lib-{res.batch:03d}", "doc": res.doc,
        "sha256": hashlib.sha256(res.doc.encode()).hexdigest(), "in_library": True,
        "source_room_id": res.room_id, "candidate_index": res.candidate_index,
        "library_coverage": res.coverage,
    }  # fmt: skip


def _runs_phase(b: _Build, phase: str) -> PhaseReport:
    """The matrix (every library machine on the training rooms) or the bank (on the test rooms)."""
    split, per_batch, runs, to_rows = (
        ("train", MATRIX_ROOMS_PER_BATCH, b.params.rating_runs, _matrix_rows)
        if phase == "matrix"
        else ("test", BANK_ROOMS_PER_BATCH, b.params.bank_runs, _bank_rows)
    )
    rooms = store.rooms_of(b.engine, split)
    machines = tuple(store.library_of(b.engine))
    chunks = _chunks(len(rooms), per_batch)
    ph = _Phase(b, phase, [len(c) * len(machines) * runs for c in chunks])
    jobs = [
        RunsJob(i, phase, b.params.seed, tuple(rooms[r] for r in chunks[i]), machines, runs,
                b.params.sim)
        for i in ph.todo()
    ]  # fmt: skip
    for res in b.executor.imap_unordered(runs_task, jobs):
        ph.commit(res.batch, to_rows(res))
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
    b = _Build(engine, params, executor, progress, on_commit)
    report.phases.append(_generated_rooms_phase(b, "train", params.train_rooms))
    report.phases.append(_test_rooms_phase(b))
    report.phases.append(_library_phase(b))
    report.phases.append(_runs_phase(b, "matrix"))
    if params.bank_runs > 0:
        report.phases.append(_runs_phase(b, "bank"))
    report.phases.append(pictures_phase(b.engine, b.params, b.executor, b.progress, b.on_commit))
    store.mark_complete(engine)
    return report
