"""The console's pictures of runs, drawn where the simulator is and stored in the database.

The server does not import the simulator, so what the console shows of runs is drawn here: for
each machine a run in a standard room (``machines.picture``), for each room whose map is known a
run of its best machine on that map (``room_pictures``, migration 0004). The build draws those of
its library and its rooms (``fleetrec/build/pictures.py``); ``fleetrec machines pictures`` and
``fleetrec demo`` (after its fleets) draw the rest: uploaded machines, fleet rooms whose robot sent
a map reference (``meta.ref``) that resolves here, and rooms whose best machine has changed.

A room's best machine: a training room's by its row of R (``ratings``), a test room's by its
bank of runs (``bank``), any other room's by the measured means of its trials (``trials``).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from itertools import chain
from typing import Any

from sqlalchemy import Connection, Engine, delete, func, insert, select, update

from fleetrec.build.executor import Executor, InlineExecutor
from formats import SPLITS, Machine, derive_seed
from server.db import BankRun, Rating, Room, RoomMachineStats, RoomPicture
from server.db import Machine as MachineRow
from simulator import CELL_M, SimSettings, generate_room, load_room, run_png, simulate
from simulator import Room as SimRoom

STANDARD_ROOM = (0, 0)
"""The standard room every machine is shown in: generated room 0 of seed 0."""
PER_JOB = 8
"""Pictures drawn by one job of the executor."""
PER_COMMIT = 32
"""Pictures stored by one transaction."""


@dataclass(frozen=True)
class Picture:
    """One picture to draw: a machine's run in the standard room, or in a room on its map."""

    kind: str
    """``machine`` (``target`` is the machine) or ``room`` (``target`` is the room)."""
    target: int
    title: str
    machine_id: int
    doc: str
    seed: int
    room: bytes | str | None = None
    """The room's bytes, or the reference its robot sent; None for the standard room."""
    resolution_m: float = CELL_M
    basis: str | None = None
    mean: float | None = None


@dataclass(frozen=True)
class Drawn:
    """A picture drawn (``png``), or why it could not be (``error``)."""

    picture: Picture
    png: bytes | None
    coverage: float
    error: str | None = None


@dataclass(frozen=True)
class PictureJob:
    """A few pictures for one worker, with the simulation settings they are drawn with."""

    pictures: tuple[Picture, ...]
    sim: SimSettings


def _room_of(p: Picture) -> SimRoom:
    if p.room is None:
        return generate_room(*STANDARD_ROOM)
    if isinstance(p.room, bytes):
        return SimRoom.from_bytes(p.room, source=f"room {p.target}")
    return load_room(p.room, p.resolution_m)


def picture_task(job: PictureJob) -> list[Drawn]:
    """Draw a job's pictures (a room that cannot be loaded gives an error, not an exception)."""
    out = []
    for p in job.pictures:
        try:
            room = _room_of(p)
        except (OSError, ValueError) as exc:
            out.append(Drawn(p, None, 0.0, f"{type(exc).__name__}: {exc}"))
            continue
        run = simulate(room, Machine.from_json(p.doc), p.seed, job.sim, trajectory=True,
                       keep_covered=True)  # fmt: skip
        title = f"{p.title}: coverage {run.coverage:.3f}"
        out.append(Drawn(p, run_png(room, run, job.sim.radius2_cells, title), run.coverage))
    return out


def machine_pictures(
    conn: Connection, *, seed: int, redraw: bool = False, library_only: bool = False
) -> list[Picture]:
    """Machines without a picture (all with ``redraw``), from one start in the standard room."""
    q = select(MachineRow.id, MachineRow.doc).order_by(MachineRow.id)
    if library_only:
        q = q.where(MachineRow.in_library.is_(True))
    if not redraw:
        q = q.where(MachineRow.picture.is_(None))
    start = derive_seed(seed, "picture", "machine")  # the same start for every machine
    return [
        Picture("machine", int(i), f"machine {i} in the standard room", int(i), str(d), start)
        for i, d in conn.execute(q)
    ]


def _argmax(rows: Iterable[tuple[Any, Any, Any]]) -> dict[int, tuple[int, float]]:
    """Per room, the machine of the highest value (the lowest id among equals)."""
    best: dict[int, tuple[int, float]] = {}
    for room_id, machine_id, value in rows:
        r, m, v = int(room_id), int(machine_id), float(value)
        old = best.get(r)
        if old is None or v > old[1] or (v == old[1] and m < old[0]):
            best[r] = (m, v)
    return best


def best_machines(conn: Connection, rooms: dict[int, str]) -> dict[int, tuple[int, str, float]]:
    """Per room (id -> split): its best machine, the basis it is best on, and its mean there."""
    ids = list(rooms)
    train = [r for r in ids if rooms[r] == "train"]
    test = [r for r in ids if rooms[r] == "test"]
    out: dict[int, tuple[int, str, float]] = {}
    if train:
        q = select(Rating.room_id, Rating.machine_id, Rating.coverage)
        for r, (m, v) in _argmax(conn.execute(q.where(Rating.room_id.in_(train)))).items():
            out[r] = (m, "ratings", v)
    if test:
        q2 = (
            select(BankRun.room_id, BankRun.machine_id, func.avg(BankRun.coverage))
            .where(BankRun.room_id.in_(test))
            .group_by(BankRun.room_id, BankRun.machine_id)
        )
        for r, (m, v) in _argmax(conn.execute(q2)).items():
            out[r] = (m, "bank", v)
    rest = [r for r in ids if r not in out]
    if rest:
        s = RoomMachineStats
        q3 = select(s.room_id, s.machine_id, s.total / s.n).where(s.room_id.in_(rest), s.n > 0)
        for r, (m, v) in _argmax(conn.execute(q3)).items():
            out[r] = (m, "trials", v)
    return out


def _map_of(split: str, grid: bytes | None, meta: str) -> tuple[bytes | str, float] | None:
    """The room's map: its stored grid, or the reference its robot sent (fleet rooms)."""
    if grid is not None:
        return bytes(grid), CELL_M
    try:
        m = json.loads(meta or "{}")
    except ValueError:
        return None
    ref = m.get("ref") if isinstance(m, dict) else None
    if split != "fleet" or not isinstance(ref, str) or not ref:
        return None
    res = m.get("resolution_m")
    return ref, float(res) if isinstance(res, int | float) and res > 0 else CELL_M


def room_pictures(
    conn: Connection,
    *,
    seed: int,
    redraw: bool = False,
    splits: Sequence[str] = SPLITS,
) -> list[Picture]:
    """Rooms with a map and a best machine whose picture is missing or shows another machine."""
    rows = conn.execute(
        select(Room.id, Room.name, Room.split, Room.grid, Room.meta, RoomPicture.machine_id)
        .outerjoin(RoomPicture, RoomPicture.room_id == Room.id)
        .where(Room.split.in_(list(splits)))
        .order_by(Room.id)
    ).all()
    maps = {int(r.id): (r, found) for r in rows if (found := _map_of(r.split, r.grid, r.meta))}
    best = best_machines(conn, {i: str(r.split) for i, (r, _) in maps.items()})
    todo = [i for i in maps if i in best and (redraw or maps[i][0].machine_id != best[i][0])]
    docs = dict(
        conn.execute(
            select(MachineRow.id, MachineRow.doc).where(
                MachineRow.id.in_(sorted({best[i][0] for i in todo}))
            )
        ).all()
    )
    out = []
    for i in todo:
        (r, (room, res)), (m, basis, mean) = maps[i], best[i]
        start = derive_seed(seed, "picture", "room", i)
        title = f"{r.name}: machine {m}"
        out.append(Picture("room", i, title, m, str(docs[m]), start, room, res, basis, mean))
    return out


def store_drawn(conn: Connection, drawn: Sequence[Drawn]) -> int:
    """Store drawn pictures (a room's replaces its old one); how many were stored."""
    n = 0
    for d in drawn:
        p = d.picture
        if d.png is None:
            continue
        if p.kind == "machine":
            conn.execute(update(MachineRow).where(MachineRow.id == p.target).values(picture=d.png))
        else:
            conn.execute(delete(RoomPicture).where(RoomPicture.room_id == p.target))
            conn.execute(
                insert(RoomPicture).values(
                    room_id=p.target, machine_id=p.machine_id, basis=p.basis, mean=p.mean,
                    coverage=d.coverage, png=d.png, sha256=hashlib.sha256(d.png).hexdigest(),
                )
            )  # fmt: skip
        n += 1
    return n


def draw_and_store(
    engine: Engine,
    pictures: Sequence[Picture],
    sim: SimSettings,
    executor: Executor | None = None,
    on_stored: Callable[[int, list[Drawn]], None] | None = None,
) -> tuple[int, list[Drawn]]:
    """Draw ``pictures`` on ``executor`` and store them as they come; (stored, not drawable)."""
    jobs = [
        PictureJob(tuple(pictures[i : i + PER_JOB]), sim) for i in range(0, len(pictures), PER_JOB)
    ]
    stored, batch = 0, 0
    failed: list[Drawn] = []
    pending: list[Drawn] = []
    done = (executor or InlineExecutor()).imap_unordered(picture_task, jobs)
    for drawn in chain(done, [None]):  # None: the end, store what is left
        if drawn is not None:
            failed += [d for d in drawn if d.png is None]
            pending += drawn
        if pending and (drawn is None or len(pending) >= PER_COMMIT):
            with engine.begin() as conn:
                stored += store_drawn(conn, pending)
            if on_stored is not None:
                on_stored(batch, pending)
            batch, pending = batch + 1, []
    return stored, failed


def draw_pictures(
    engine: Engine,
    *,
    sim: SimSettings | None = None,
    seed: int = 0,
    redraw: bool = False,
    executor: Executor | None = None,
) -> int:
    """Draw and store every missing or stale picture of machines and rooms; how many."""
    from fleetrec.build.store import stored_params

    with engine.connect() as conn:
        built = stored_params(conn)
        todo = machine_pictures(conn, seed=seed, redraw=redraw)
        todo += room_pictures(conn, seed=seed, redraw=redraw)
    if sim is None:
        sim = built.sim if built is not None else SimSettings()
    return draw_and_store(engine, todo, sim, executor)[0]


def draw_pictures_at(url: str, *, sim: SimSettings | None = None, seed: int = 0) -> int:
    """``draw_pictures`` on the database at ``url``."""
    from server.db import create_db_engine

    engine = create_db_engine(url)
    try:
        return draw_pictures(engine, sim=sim, seed=seed)
    finally:
        engine.dispose()
