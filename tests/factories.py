"""Factories that make the tests' world: rooms, machines, settings, a seeded library."""

from __future__ import annotations

from typing import Any

import numpy as np
from sqlalchemy import Engine

from fleetrec.build import store
from formats import Machine, stream
from simulator.randmachine import random_machines
from simulator.room import Room


def box_room(rows: int = 120, cols: int = 200, wall: int = 2, pillars: bool = False) -> Room:
    """A walled rectangle, optionally with a few square pillars."""
    free = np.zeros((rows, cols), bool)
    free[wall:-wall, wall:-wall] = True
    if pillars:
        for r, c in (
            (rows // 3, cols // 4),
            (2 * rows // 3, cols // 2),
            (rows // 2, 3 * cols // 4),
        ):
            free[r - 4 : r + 4, c - 4 : c + 4] = False
    return Room(free=free, name=f"box-{rows}x{cols}")


def machine(
    states: list[tuple[str, dict[str, Any]]],
    transitions: list[tuple[str, str, list[str]]] | None = None,
    timers: dict[str, float] | None = None,
    initial: str | None = None,
) -> Machine:
    """A machine from compact tuples: states (name, instruction), transitions (from, on, to)."""
    return Machine.from_dict(
        {
            "format": "fleetrec.machine/1",
            "states": [{"name": n, "instruction": ins} for n, ins in states],
            "initial": initial or states[0][0],
            "timers": [{"name": k, "seconds": v} for k, v in (timers or {}).items()],
            "transitions": [{"from": f, "on": e, "to": t} for f, e, t in transitions or []],
        }
    )


def drive(v: float, w: float) -> dict[str, Any]:
    """A drive instruction."""
    return {"kind": "drive", "v": v, "w": w}


def spiral(v0: float) -> dict[str, Any]:
    """A spiral instruction."""
    return {"kind": "spiral", "v0": v0}


def bouncer() -> Machine:
    """Drive straight; on collision spin for a random while, then go on."""
    return machine(
        [("go", drive(1.0, 0.0)), ("turn", drive(0.0, 0.6))],
        [("go", "collision", ["turn"]), ("turn", "t0", ["go"])],
        timers={"t0": 0.4},
    )


def synthetic_library(engine: Engine, rooms: int = 40, machines: int = 10, seed: int = 0) -> None:
    """``machines`` random machines rated by a rank-3 R on ``rooms`` bare training rooms."""
    rng = stream(seed)
    R = np.clip(rng.random((rooms, 3)) @ rng.random((3, machines)) * 0.4 + 0.05, 0, 1)
    docs = [m.to_json(indent=None) for m in random_machines(machines, seed)]
    with engine.begin() as conn:
        store.insert_synthetic(conn, R, docs)
