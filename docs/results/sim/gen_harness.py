"""Write the inputs of ``bench sim``'s moving runs (seed 7000) as a C header for ``harness.c``.

    python docs/results/sim/gen_harness.py inputs.h

The header holds the standard room (its pose region, and the kernel's grid with the quiet bit),
the footprint offsets, and for each moving machine (0 bouncer, 1 backoff, 2 spiral) its arrays,
start pose and xorshift64* state: what ``profile.md``'s callgrind runs read.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from fleetrec.bench.sim import BENCH_SETTINGS, moving_machines, standard_room
from simulator import compile_machine, footprint_offsets, kernel_grid, prepare


def c_array(name: str, values: Any, ctype: str) -> str:
    """A static C array of ``values``."""
    flat = np.asarray(values).ravel()
    text = [repr(float(v)) if ctype == "double" else str(int(v)) for v in flat] or ["0"]
    return f"static const {ctype} {name}[{max(flat.size, 1)}] = {{{','.join(text)}}};"


def main(path: str) -> None:
    """Write the header to ``path``."""
    room, s = standard_room(), BENCH_SETTINGS
    g = room.geometry(s.radius2_cells)
    probe = s.bump_distance_radii * s.radius_cells
    disk, edge_ptr, edge = footprint_offsets(g.radius2, room.shape[1])
    out = [
        "#include <stdint.h>",
        c_array("FITS", g.fits_flat, "uint8_t"),
        c_array("GRID", kernel_grid(g, probe), "uint8_t"),
        c_array("DISK", disk, "int64_t"),
        c_array("EDGE_PTR", edge_ptr, "int64_t"),
        c_array("EDGE", edge, "int64_t"),
        f"#define WIDTH {room.shape[1]}",
        f"#define NCELLS {g.fits_flat.size}",
        f"#define NDISK {disk.size}",
    ]
    for i, machine in enumerate(moving_machines().values()):
        m = compile_machine(machine, s.n_bumps, s.tick_s)
        inp = prepare(room, m, 7000, s)
        for name, arr, ctype in (
            ("KINDS", m.kinds, "int64_t"),
            ("VV", m.v_or_v0, "double"),
            ("DW", m.drive_w, "double"),
            ("TT", m.timer_ticks, "int64_t"),
            ("TP", m.trans_ptr, "int64_t"),
            ("TO", m.trans_to, "int64_t"),
        ):
            out.append(c_array(f"{name}{i}", arr, ctype))
        start = (inp.start.x, inp.start.y, inp.start.heading)
        out.append(f"static const double START{i}[3] = {{{','.join(map(repr, start))}}};")
        meta = (m.kinds.size, m.timer_ticks.size, m.n_events, m.initial, 0)
        out.append(f"static const int64_t META{i}[5] = {{{','.join(map(str, meta))}}};")
        out.append(f"static const uint64_t RNG{i} = {inp.rng_seed}ULL;")
    angles = np.radians(np.array(s.bump_angles_deg))
    out += [
        c_array("PCOS", np.cos(angles), "double"),
        c_array("PSIN", np.sin(angles), "double"),
        f"#define PROBE_DIST {probe!r}",
        f"#define VMAX {s.max_speed_m_s / s.cell_m!r}",
        f"#define WMAX {s.max_turn_rad_s!r}",
        f"#define SPIRAL {s.spiral_speed!r}",
        f"#define DT {s.tick_s!r}",
        f"#define NTICKS {s.n_ticks}",
    ]
    with open(path, "w") as fh:
        fh.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(sys.argv[1])
