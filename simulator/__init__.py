"""The paper's disk robot running state machines in furnished rooms (numba kernel, seeded).

Public API: ``Room`` and ``import_image`` (rooms), ``Machine`` and ``random_machines`` (state
machines), ``SimSettings`` and ``simulate`` (a run), ``RunResult``.
"""

from simulator.images import import_image
from simulator.machine import Machine, MachineError
from simulator.randmachine import random_machines
from simulator.room import Room, RoomError
from simulator.run import RunResult, simulate
from simulator.settings import CELL_M, SimSettings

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
