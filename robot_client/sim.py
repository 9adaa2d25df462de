"""Robots' runs in a pool of processes: a room reference, a machine document and a seed in, a
coverage out. Workers load each room and compile each machine once."""

from __future__ import annotations

import asyncio
import json
import multiprocessing as mp
from concurrent.futures import Executor, ProcessPoolExecutor
from functools import lru_cache
from typing import Any

from formats import Machine
from simulator import CompiledMachine, Room, SimSettings, compile_machine, load_room, simulate


@lru_cache(maxsize=64)
def _room(ref: str, resolution_m: float) -> Room:
    return load_room(ref, resolution_m)


@lru_cache(maxsize=8)
def _settings(settings_json: str) -> SimSettings:
    return SimSettings.model_validate_json(settings_json)


@lru_cache(maxsize=512)
def _machine(doc: str, settings_json: str) -> CompiledMachine:
    s = _settings(settings_json)
    return compile_machine(Machine.from_json(doc), s.n_bumps, s.tick_s)


def run_coverage(
    room_ref: str, resolution_m: float, machine_doc: str, seed: int, settings_json: str
) -> float:
    """One run's coverage (in a worker process, or here)."""
    room = _room(room_ref, resolution_m)
    machine = _machine(machine_doc, settings_json)
    return float(simulate(room, machine, seed, _settings(settings_json)).coverage)


class SimPool:
    """Simulations off the event loop: in ``workers`` processes, or in a thread if 0."""

    def __init__(self, settings: SimSettings | None = None, workers: int = 2) -> None:
        self.settings = settings or SimSettings()
        self._settings_json = self.settings.model_dump_json()
        self._pool: Executor | None = (
            ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
            if workers > 0
            else None
        )

    async def coverage(
        self, room_ref: str, resolution_m: float, machine: dict[str, Any], seed: int
    ) -> float:
        """The coverage of one run of ``machine`` in the room ``room_ref`` from seed ``seed``."""
        doc = json.dumps(machine, sort_keys=True)
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(
            self._pool, run_coverage, room_ref, resolution_m, doc, seed, self._settings_json
        )

    def close(self) -> None:
        """Stop the worker processes."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> SimPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
