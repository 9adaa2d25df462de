"""Pictures of library machines: a run of each in a standard room, stored with the machine.

The server does not import the simulator, so the picture a machine's card shows is drawn here,
where machines enter the library (after ``fleetrec build``, by ``fleetrec demo``, or by
``fleetrec machines pictures``), and stored in ``machines.picture``.
"""

from __future__ import annotations

from sqlalchemy import Engine, select, update

from server.db.models import Machine as MachineRow
from simulator.machine import Machine
from simulator.render import run_png
from simulator.roomgen import generate_room
from simulator.run import simulate
from simulator.settings import SimSettings

STANDARD_ROOM = (0, 0)
"""The standard room every machine is shown in: generated room 0 of seed 0."""


def draw_pictures(
    engine: Engine, *, sim: SimSettings | None = None, seed: int = 1, redraw: bool = False
) -> int:
    """Draw and store a run of every library machine without a picture; how many were drawn."""
    sim = sim or SimSettings()
    room = generate_room(*STANDARD_ROOM)
    q = select(MachineRow.id, MachineRow.doc).where(MachineRow.in_library.is_(True))
    if not redraw:
        q = q.where(MachineRow.picture.is_(None))
    with engine.connect() as conn:
        todo = conn.execute(q.order_by(MachineRow.id)).all()
    for machine_id, doc in todo:
        run = simulate(room, Machine.from_json(doc), seed, sim, trajectory=True, keep_covered=True)
        title = f"machine {machine_id} in the standard room: coverage {run.coverage:.3f}"
        png = run_png(room, run, sim.radius2_cells, title)
        with engine.begin() as conn:
            conn.execute(update(MachineRow).where(MachineRow.id == machine_id).values(picture=png))
    return len(todo)
