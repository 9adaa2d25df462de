"""The paper's disk robot running state machines in furnished rooms (numba kernel, seeded).

Public API: ``Room`` and ``import_image`` (rooms), ``Machine`` and ``random_machines`` (state
machines), ``SimSettings`` and ``simulate`` (a run), ``RunResult``.

The names are imported on first use (PEP 562), so that ``import simulator.settings`` does not
load numba, SciPy and Pillow: the command line starts at once and pays only for what it runs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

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
    "CELL_M": "simulator.units",
    "CompiledMachine": "simulator.machine",
    "MachineTable": "simulator.run",
    "Room": "simulator.room",
    "SimSettings": "simulator.settings",
    "compile_machine": "simulator.machine",
    "folder_rooms": "simulator.sources",
    "footprint_offsets": "simulator.footprint",
    "generate_home": "simulator.homegen",
    "generate_room": "simulator.roomgen",
    "import_image": "simulator.images",
    "kernel_grid": "simulator.footprint",
    "load_room": "simulator.sources",
    "numba_kernel": "simulator.run",
    "prepare": "simulator.run",
    "random_machine": "simulator.randmachine",
    "random_machines": "simulator.randmachine",
    "render_run": "simulator.render",
    "run_png": "simulator.render",
    "simulate": "simulator.run",
    "simulate_batch": "simulator.run",
    "warm_up": "simulator.run",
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

__getattr__ = lazy_attributes(__name__, _WHERE)
