"""The C yardsticks of ``fleetrec bench sim``: ``fleetrec/bench/csrc/bounce.c`` compiled with the
system's gcc when the benchmark runs, and one run's inputs laid out for it (ctypes)."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from simulator import CompiledMachine, Room, SimSettings, prepare

C_SOURCE = Path(__file__).with_name("csrc") / "bounce.c"
C_FLAGS = ("-O3", "-march=native", "-shared", "-fPIC")

_I64P = ctypes.POINTER(ctypes.c_int64)
_F64P = ctypes.POINTER(ctypes.c_double)
_U8P = ctypes.POINTER(ctypes.c_uint8)
_I64, _F64 = ctypes.c_int64, ctypes.c_double
_C_ARGS: list[Any] = [
    _U8P, _I64, _I64P, _I64, _I64P, _I64P, _F64, _F64, _F64,
    _I64, _I64P, _F64P, _F64P, _I64, _I64P, _I64P, _I64P, _I64, _I64, _I64,
    _F64P, _F64P, _F64, _F64, _F64, _F64, _F64, _I64, ctypes.c_uint64,
    _U8P, _I64, _I64P, _I64P,
]  # fmt: skip


def build_c_kernel(workdir: str) -> tuple[tuple[Any, Any] | None, str]:
    """Compile ``bounce.c`` with the system's gcc: ((yardstick, same algorithm) or None, compiler
    or the reason)."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return None, "no gcc on PATH"
    lib = os.path.join(workdir, "bounce.so")
    proc = subprocess.run(
        [gcc, *C_FLAGS, "-o", lib, str(C_SOURCE), "-lm"], capture_output=True, text=True
    )
    if proc.returncode != 0:
        return None, f"gcc failed: {proc.stderr.strip()[:300]}"
    dll = ctypes.CDLL(lib)
    fns = (dll.fleetrec_c_run, dll.fleetrec_c_run_same)
    for fn in fns:
        fn.argtypes = _C_ARGS
        fn.restype = ctypes.c_int64
    version = subprocess.run([gcc, "-dumpfullversion"], capture_output=True, text=True)
    return fns, f"gcc {version.stdout.strip()} {' '.join(C_FLAGS[:2])}"


class CRun:
    """One run's inputs laid out for the C kernels, so that the timed call is the kernel alone:
    the yardstick reads the pose region, the same-algorithm kernel the numba kernel's grid."""

    def __init__(self, room: Room, machine: CompiledMachine, seed: int, s: SimSettings) -> None:
        from simulator import footprint_offsets, kernel_grid

        inp = prepare(room, machine, seed, s)
        self.inputs = inp
        g, m = inp.geometry, inp.machine
        disk, edge_ptr, edge = footprint_offsets(g.radius2, inp.width)
        angles = inp.probe_angles
        self._keep: list[npt.NDArray[Any]] = [
            g.fits_flat, disk, edge_ptr, edge, m.kinds, m.v_or_v0, m.drive_w, m.timer_ticks,
            m.trans_ptr, m.trans_to, np.cos(angles), np.sin(angles),
            kernel_grid(g, inp.probe_dist),
        ]  # fmt: skip
        self.covered = np.zeros(g.fits_flat.size, np.uint8)
        self.events = np.zeros(m.n_events, np.int64)
        self.n_trans = np.zeros(1, np.int64)
        k = [a.ctypes for a in self._keep]
        self.grids = (k[0].data_as(_U8P), k[12].data_as(_U8P))
        self.args = (
            inp.width, k[1].data_as(_I64P), disk.size, k[2].data_as(_I64P),
            k[3].data_as(_I64P), inp.start.x, inp.start.y, inp.start.heading,
            m.kinds.size, k[4].data_as(_I64P), k[5].data_as(_F64P), k[6].data_as(_F64P),
            m.timer_ticks.size, k[7].data_as(_I64P), k[8].data_as(_I64P), k[9].data_as(_I64P),
            m.n_events, m.initial, s.n_bumps, k[10].data_as(_F64P), k[11].data_as(_F64P),
            inp.probe_dist, inp.v_max_cells, s.max_turn_rad_s, s.spiral_speed, s.tick_s,
            s.n_ticks, inp.rng_seed, self.covered.ctypes.data_as(_U8P), self.covered.size,
            self.events.ctypes.data_as(_I64P), self.n_trans.ctypes.data_as(_I64P),
        )  # fmt: skip

    def __call__(self, fn: Any, same: bool = False) -> tuple[int, list[int], int]:
        """Run it: (covered cells, event counts, transitions)."""
        self.events[:] = 0
        n_cov = int(fn(self.grids[same], *self.args))
        return n_cov, [int(e) for e in self.events], int(self.n_trans[0])
