"""Draw the README's picture of a run: the benchmark room, a good random machine, 5 minutes."""

from __future__ import annotations

from pathlib import Path

from simulator.randmachine import random_machines
from simulator.render import render_run
from simulator.roomgen import generate_room
from simulator.run import simulate
from simulator.settings import SimSettings

OUT = Path(__file__).with_name("img") / "run.png"


def main() -> None:
    """Pick the best of 60 random machines on the benchmark room and draw its run."""
    room = generate_room(0, 0, width_cells=300, height_cells=180, shape="rect")
    s = SimSettings()
    machines = random_machines(60, 1)
    best = max(range(len(machines)), key=lambda i: simulate(room, machines[i], 1, s).coverage)
    r = simulate(room, machines[best], 1, s, trajectory=True, keep_covered=True)
    title = f"random machine {best} of seed 1, 5 minutes: coverage {r.coverage:.3f}"
    render_run(room, r, s.radius2_cells, OUT, title)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
