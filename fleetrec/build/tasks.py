"""The work of a build, cut into batches: pure functions of picklable jobs, run on any worker.

Every random thing a job does is named by the build seed, its phase's number (``PHASES``) and
the keys of what it makes, by the rule of ``formats.seeds``; so a batch gives the same result in
any process, on any engine, in any order.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from fleetrec.build.params import PHASES, is_home
from formats import Machine, derive_seed, features_json, map_features, stream
from simulator import (
    CompiledMachine,
    MachineTable,
    Room,
    SimSettings,
    compile_machine,
    generate_home,
    generate_room,
    random_machine,
    simulate_batch,
)


def room_generator_seed(build_seed: int, split: str) -> int:
    """The seed G of a split's room generator, ``derive_seed(build_seed, "rooms", split)``:
    room i of the split is ``generated:G:i`` (``home:G:i`` where the build mixes in homes)."""
    return derive_seed(build_seed, "rooms", split)


@dataclass(frozen=True)
class GeneratedRoom:
    """A room made by a worker, ready to store."""

    index: int
    name: str
    data: bytes
    rows: int
    cols: int
    floor_cells: int
    meta: str
    features: str | None = None
    """The map's features (``formats.features_json``)."""


@dataclass(frozen=True)
class RoomsJob:
    """Generate rooms ``indices`` of one split."""

    batch: int
    split: str
    build_seed: int
    indices: tuple[int, ...]
    radius2: int
    homes_share: float = 0.0
    """The share of the split's rooms that are whole homes (``params.is_home``)."""


def describe_room(index: int, name: str, room: Room, radius2: int) -> GeneratedRoom:
    """Serialise a room with its floor size for storing."""
    return GeneratedRoom(
        index=index,
        name=name,
        data=room.to_bytes(),
        rows=room.shape[0],
        cols=room.shape[1],
        floor_cells=room.geometry(radius2).floor_cells,
        meta=json.dumps(room.meta, sort_keys=True),
        features=features_json(map_features(room.free, room.cell_m)),
    )


def rooms_task(job: RoomsJob) -> tuple[int, list[GeneratedRoom]]:
    """Generate the rooms of a job."""
    gen_seed = room_generator_seed(job.build_seed, job.split)
    out = []
    for i in job.indices:
        home = is_home(i, job.homes_share)
        room = generate_home(gen_seed, i) if home else generate_room(gen_seed, i)
        out.append(describe_room(i, f"{job.split}-{i:04d}", room, job.radius2))
    return job.batch, out


@lru_cache(maxsize=512)
def _compiled(doc: str, n_bumps: int, tick_s: float) -> CompiledMachine:
    return compile_machine(Machine.from_json(doc), n_bumps, tick_s)


@lru_cache(maxsize=8)
def _table(docs: tuple[str, ...], n_bumps: int, tick_s: float) -> MachineTable:
    """The machines of a job as one table; a worker builds it once for the jobs that share them."""
    return MachineTable.of([_compiled(doc, n_bumps, tick_s) for doc in docs])


@dataclass(frozen=True)
class LibraryJob:
    """Try ``candidates`` random machines on one library room; keep the best."""

    batch: int
    room_id: int
    room: bytes
    build_seed: int
    candidates: int
    settings: SimSettings


@dataclass(frozen=True)
class LibraryResult:
    """The best candidate of a library room: ties go to the lowest index."""

    batch: int
    room_id: int
    candidate_index: int
    coverage: float
    doc: str
    coverages: tuple[float, ...]


def candidate_machine(build_seed: int, room_id: int, index: int) -> Machine:
    """Candidate ``index`` of library room ``room_id``."""
    return random_machine(stream(derive_seed(build_seed, PHASES["candidate"], room_id), index))


def library_task(job: LibraryJob) -> LibraryResult:
    """Run every candidate once on the room and return the best."""
    room = Room.from_bytes(job.room)
    s = job.settings
    candidates = [candidate_machine(job.build_seed, job.room_id, i) for i in range(job.candidates)]
    compiled = [compile_machine(m, s.n_bumps, s.tick_s) for m in candidates]
    tasks = [
        (i, derive_seed(job.build_seed, PHASES["library"], job.room_id, i))
        for i in range(len(compiled))
    ]
    coverages = [float(c) for c in simulate_batch(room, compiled, tasks, s)]
    best_i, best_cov, best_m = -1, -1.0, None
    for i, cov in enumerate(coverages):
        if cov > best_cov:
            best_i, best_cov, best_m = i, cov, candidates[i]
    assert best_m is not None
    return LibraryResult(
        batch=job.batch,
        room_id=job.room_id,
        candidate_index=best_i,
        coverage=best_cov,
        doc=best_m.to_json(indent=None),
        coverages=tuple(coverages),
    )


@dataclass(frozen=True)
class RunsJob:
    """Run every machine ``runs`` times on every room: a batch of the matrix, the bank or the
    tuning's noise bank (``purpose``, a key of ``PHASES``)."""

    batch: int
    purpose: str
    build_seed: int
    rooms: tuple[tuple[int, bytes], ...]
    machines: tuple[tuple[int, str], ...]
    runs: int
    settings: SimSettings


@dataclass(frozen=True)
class RunsResult:
    """Coverages of a ``RunsJob``: shape (rooms, machines, runs), and their seeds."""

    batch: int
    room_ids: tuple[int, ...]
    machine_ids: tuple[int, ...]
    coverage: np.ndarray
    seeds: np.ndarray


def runs_task(job: RunsJob) -> RunsResult:
    """Run the job's machines on its rooms."""
    s = job.settings
    table = _table(tuple(doc for _, doc in job.machines), s.n_bumps, s.tick_s)
    shape = (len(job.rooms), len(job.machines), job.runs)
    phase = PHASES[job.purpose]
    seeds = np.zeros(shape, np.int64)
    for a, (room_id, _) in enumerate(job.rooms):
        for b, (machine_id, _) in enumerate(job.machines):
            for k in range(job.runs):
                seeds[a, b, k] = derive_seed(job.build_seed, phase, room_id, machine_id, k)
    cov = np.zeros(shape)
    for a, (_, data) in enumerate(job.rooms):
        tasks = [(b, int(seeds[a, b, k])) for b in range(shape[1]) for k in range(shape[2])]
        cov[a] = simulate_batch(Room.from_bytes(data), table, tasks, s).reshape(shape[1:])
    return RunsResult(
        batch=job.batch,
        room_ids=tuple(r for r, _ in job.rooms),
        machine_ids=tuple(m for m, _ in job.machines),
        coverage=cov,
        seeds=seeds,
    )
