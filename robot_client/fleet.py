"""The fleet runner: rooms and robot tokens made through the API, then one robot per room.

HTTP runs on one asyncio loop (one httpx client, its connections shared by all robots); the runs
are simulated in a pool of processes. At the end each room's trials come from the server, with
its best machine so far and, where the room's bank was computed (``bank_runs``: every library
machine run that many times in the room), the best mean coverage of the library there: what the
offline side (``fleetrec.experiment.stats``) measures the room's regret against.

Run ``t`` of a room starts from the seed ``derive_seed(seed, "run", room_id, t)`` (``run_seed``).
"""

from __future__ import annotations

import asyncio
import base64
import hashlib
import io
import json
import re
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from PIL import Image

from formats import RecommendResponse, RoomMap, RoomMetaBase, RoomRead, derive_seed
from robot_client.api import Documents, FleetClient
from robot_client.outbox import Outbox, PendingReport
from robot_client.retry import RetryPolicy
from robot_client.robot import Robot
from robot_client.sim import SimPool
from simulator import CELL_M, folder_rooms, load_room


@dataclass(frozen=True)
class FleetRoom:
    """A room of the fleet: its name on the server and where its grid comes from."""

    room_id: str
    ref: str
    """``generated:SEED:INDEX``, or the path of a ``.room`` file or a PNG/PGM map."""
    resolution_m: float = CELL_M


def generated_rooms(n: int, *, seed: int = 7, prefix: str = "fleet") -> list[FleetRoom]:
    """``n`` generated rooms (seed ``seed``), named ``PREFIX-0000`` ..."""
    return [FleetRoom(f"{prefix}-{i:04d}", f"generated:{seed}:{i}") for i in range(n)]


def folder_fleet_rooms(folder: str | Path, n: int, *, prefix: str = "fleet") -> list[FleetRoom]:
    """The first ``n`` rooms of a folder (``.room`` files, PNG/PGM maps; an ``index.csv``)."""
    refs = folder_rooms(folder)[:n]
    return [FleetRoom(re.sub(r"[^A-Za-z0-9_.:\-]", "_", f"{prefix}-{r.name}")[:128], str(r.path),
                      r.resolution_m) for r in refs]  # fmt: skip


def room_map(room: FleetRoom) -> RoomMap:
    """The map a robot sends when it registers its room: the room's grid as the robot sees it
    (a 1-bit PNG, white is free, at the grid's cell size)."""
    grid = load_room(room.ref, room.resolution_m)
    buf = io.BytesIO()
    Image.fromarray(np.asarray(grid.free, dtype=bool)).save(buf, format="PNG", optimize=True)
    return RoomMap(image=base64.b64encode(buf.getvalue()).decode(), resolution_m=grid.cell_m)


def fleet_maps(rooms: Sequence[FleetRoom]) -> dict[str, RoomMap]:
    """Every room's map (``room_map``), by room id: a file that is not a map is refused here,
    before anything reaches a server."""
    return {room.room_id: room_map(room) for room in rooms}


@dataclass
class RoomOutcome:
    """One room at the end of a fleet run."""

    room_id: str
    strategy: str
    trials: int
    best_machine_id: int | None
    best_mean: float | None
    coverages: list[float] = field(default_factory=list, repr=False)
    """The coverage of each trial, in order."""
    bank_best: float | None = None
    """The best mean coverage of a library machine in the room, by its bank (with a bank)."""


@dataclass
class FleetResult:
    """The fleet run: rooms, the reports the server acknowledged, and the retries it took."""

    rooms: list[RoomOutcome]
    acked_ids: list[str]
    """The decision ids of the reports the server acknowledged in this run."""
    retries: int
    seconds: float

    @property
    def acked(self) -> int:
        """How many reports the server acknowledged in this run."""
        return len(self.acked_ids)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (without each room's coverages and bank)."""
        rooms = [
            {k: v for k, v in asdict(r).items() if k not in ("coverages", "bank_best")}
            for r in self.rooms
        ]
        return {"rooms": rooms, "acked": self.acked, "retries": self.retries,
                "seconds": round(self.seconds, 3)}  # fmt: skip


def run_seed(seed: int, room_id: str, trial: int) -> int:
    """The seed of a room's run of trial ``trial``: the same seed, room and trial, the same run."""
    return derive_seed(seed, "run", room_id, trial)


async def room_bank(
    room: FleetRoom, library: dict[int, dict[str, Any]], sim: SimPool, runs: int, cache: Path
) -> dict[int, float]:
    """Each library machine's mean coverage over ``runs`` runs in the room (kept in ``cache``)."""
    if cache.exists():
        stored = json.loads(cache.read_text())
        if stored.get("runs") == runs and len(stored["means"]) == len(library):
            return {int(k): float(v) for k, v in stored["means"].items()}
    seeds = range(10**9, 10**9 + runs)  # apart from the trials' start poses
    jobs = [sim.coverage(room.ref, room.resolution_m, doc, s) for doc in library.values()
            for s in seeds]  # fmt: skip
    covs = await asyncio.gather(*jobs)
    means = {m: statistics.fmean(covs[i * runs : (i + 1) * runs]) for i, m in enumerate(library)}
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps({"runs": runs, "means": means}))
    return means


def outcome(room: RoomRead, bank: dict[int, float] | None) -> RoomOutcome:
    """A room's outcome from ``GET /rooms/{id}`` (and its bank, if any)."""
    best = max(room.machines, key=lambda m: m.mean, default=None)
    return RoomOutcome(
        room_id=room.room_id, strategy=room.strategy, trials=room.trials,
        best_machine_id=None if best is None else best.machine_id,
        best_mean=None if best is None else best.mean,
        coverages=[t.coverage for t in room.history],
        bank_best=max(bank.values()) if bank else None,
    )  # fmt: skip


async def run_fleet(
    http: httpx.AsyncClient, operator_token: str, rooms: list[FleetRoom], trials: int, *,
    sim: SimPool, state_dir: str | Path, strategy: str | None = None, concurrency: int = 64,
    bank_runs: int = 0, bank_dir: str | Path | None = None, seed: int = 0,
    retry: RetryPolicy | None = None,
    on_trial: Callable[[str, PendingReport], None] | None = None, send_maps: bool = True,
    maps: Mapping[str, RoomMap] | None = None,
) -> FleetResult:  # fmt: skip
    """Register the rooms (each with its map, ``maps`` or ``fleet_maps``'s, unless not
    ``send_maps``), run one robot per room for ``trials`` trials, and sum up.

    ``state_dir`` keeps the robots' outboxes; banks are kept in ``bank_dir`` (default: under
    ``state_dir``), one per room grid, so fleets on the same rooms share them.
    """
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    state = Path(state_dir)
    if send_maps and maps is None:
        maps = fleet_maps(rooms)
    op = FleetClient(http, operator_token, retry=retry)
    await op.health()
    tokens = {}
    for room in rooms:
        meta = RoomMetaBase(ref=room.ref, resolution_m=room.resolution_m).model_dump()
        await op.create_room(room.room_id, strategy=strategy, meta=meta, exist_ok=True,
                             room_map=maps[room.room_id] if maps is not None else None)  # fmt: skip
        tokens[room.room_id] = await op.create_token("robot", [room.room_id])
    gate = asyncio.Semaphore(max(1, concurrency))

    def runner(room: FleetRoom) -> Callable[[RecommendResponse, dict[str, Any]], Any]:
        async def run(d: RecommendResponse, machine: dict[str, Any]) -> float:
            return await sim.coverage(
                room.ref, room.resolution_m, machine, run_seed(seed, room.room_id, d.trial)
            )

        return run

    documents: Documents = {}  # machine documents by digest, fetched once for the whole fleet
    robots = [
        Robot(FleetClient(http, tokens[r.room_id], retry=retry, documents=documents), r.room_id,
              runner(r),
              Outbox(state / "outbox" / r.room_id), trials, on_trial)
        for r in rooms
    ]  # fmt: skip

    await asyncio.gather(*(r.run(gate) for r in robots))
    library: dict[int, dict[str, Any]] = {}
    if bank_runs > 0:
        for m in await op.machines(library=True):
            library[m.machine_id] = await op.machine(m.machine_id)
    outcomes = []
    for room in rooms:
        bank = None
        if library:  # a bank belongs to a grid, a library and settings: rooms of one grid share it
            what = (
                f"{room.ref}@{room.resolution_m}|{sorted(library)}|{sim.settings.model_dump_json()}"
            )
            key = hashlib.sha256(what.encode()).hexdigest()[:16]
            cache = Path(bank_dir or state / "banks") / f"{key}.json"
            bank = await room_bank(room, library, sim, bank_runs, cache)
        outcomes.append(outcome(await op.room(room.room_id), bank))
    acked = [d for r in robots for d, _, _ in r.log.acked]
    return FleetResult(
        rooms=outcomes, acked_ids=acked, seconds=loop.time() - t0,
        retries=op.retries + sum(r.client.retries for r in robots),
    )  # fmt: skip
