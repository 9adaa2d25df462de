"""The paper's disk robot running state machines in furnished rooms (numba kernel, seeded).

Public API: ``Room`` and ``import_image`` (rooms), ``Machine`` and ``random_machines`` (state
machines), ``SimSettings`` and ``simulate`` (a run), ``RunResult``.

The names are imported on first use (PEP 562), so that ``import simulator.settings`` does not
load numba, SciPy and Pillow: the command line starts at once and pays only for what it runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_face

if TYPE_CHECKING:
    from simulator.footprint import footprint_offsets, kernel_grid
    from simulator.homegen import generate_home
    from simulator.images import import_image
    from simulator.machine import CompiledMachine, compile_machine
    from simulator.randmachine import random_machine, random_machines
    from simulator.render import render_run, run_png
    from simulator.room import Room
    from simulator.roomgen import generate_room
    from simulator.run import (
        MachineTable,
        numba_kernel,
        prepare,
        simulate,
        simulate_batch,
        warm_up,
    )
    from simulator.settings import SimSettings
    from simulator.sources import folder_rooms, load_room
    from simulator.units import CELL_M

_WHERE = {
    "simulator.footprint": "footprint_offsets kernel_grid",
    "simulator.homegen": "generate_home",
    "simulator.images": "import_image",
    "simulator.machine": "CompiledMachine compile_machine",
    "simulator.randmachine": "random_machine random_machines",
    "simulator.render": "render_run run_png",
    "simulator.room": "Room",
    "simulator.roomgen": "generate_room",
    "simulator.run": "MachineTable numba_kernel prepare simulate simulate_batch warm_up",
    "simulator.settings": "SimSettings",
    "simulator.sources": "folder_rooms load_room",
    "simulator.units": "CELL_M",
}

__all__ = [
    "CELL_M",
    "CompiledMachine",
    "MachineTable",
    "Room",
    "SimSettings",
    "compile_machine",
    "folder_rooms",
    "footprint_offsets",
    "generate_home",
    "generate_room",
    "import_image",
    "kernel_grid",
    "load_room",
    "numba_kernel",
    "prepare",
    "random_machine",
    "random_machines",
    "render_run",
    "run_png",
    "simulate",
    "simulate_batch",
    "warm_up",
]

__getattr__ = lazy_face(__name__, _WHERE)
