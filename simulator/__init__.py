"""The paper's disk robot running state machines in furnished rooms (numba kernel, seeded).

Public API: ``Room`` and ``import_image`` (rooms), ``Machine`` and ``random_machines`` (state
machines), ``SimSettings`` and ``simulate`` (a run), ``RunResult``.

The names are imported on first use (PEP 562), so that ``import simulator.settings`` does not
load numba, SciPy and Pillow: the command line starts at once and pays only for what it runs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from simulator.images import import_image
    from simulator.machine import Machine, MachineError
    from simulator.randmachine import random_machines
    from simulator.room import Room, RoomError
    from simulator.run import RunResult, simulate
    from simulator.settings import CELL_M, SimSettings

_WHERE = {
    "CELL_M": "simulator.units",
    "Machine": "simulator.machine",
    "MachineError": "simulator.machine",
    "Room": "simulator.room",
    "RoomError": "simulator.room",
    "RunResult": "simulator.run",
    "SimSettings": "simulator.settings",
    "import_image": "simulator.images",
    "random_machines": "simulator.randmachine",
    "simulate": "simulator.run",
}

__all__ = [
    "CELL_M",
    "Machine",
    "MachineError",
    "Room",
    "RoomError",
    "RunResult",
    "SimSettings",
    "import_image",
    "random_machines",
    "simulate",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'simulator' has no attribute {name!r}")
    return getattr(importlib.import_module(_WHERE[name]), name)
