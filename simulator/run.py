"""``simulate``: one run of a state machine in a room, on the numba kernel (or its Python twin)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

from formats import Machine
from simulator.footprint import footprint_offsets, kernel_grid
from simulator.kernel import (
    F64,
    I64,
    Motion,
    TableArrays,
    run_batch,
    run_kernel,
    splitmix64,
)
from simulator.machine import CompiledMachine, MachineColumns, compile_machine
from simulator.room import Room, RoomGeometry
from simulator.seeding import start_draws
from simulator.settings import SimSettings

DEFAULT_SETTINGS = SimSettings()
TRACE_HEADER = ("t", "x", "y", "heading", "state")


@dataclass(frozen=True)
class StartPose:
    """Where a run starts, in cells (x along columns, y along rows), heading in radians."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Trajectory:
    """The pose at every tick boundary: n_ticks + 1 rows of t (s), x, y (cells), heading, state."""

    t: F64
    x: F64
    y: F64
    heading: F64
    state: I64
    cell_m: float

    def cells(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """(row, column) of the centre cell at every row."""
        return self.y.astype(np.int64), self.x.astype(np.int64)

    def write_csv(self, path: str, state_names: tuple[str, ...] | None = None) -> None:
        """Write ``t,x,y,heading,state`` with x, y in metres from the top-left corner."""
        with open(path, "w") as fh:
            fh.write(",".join(TRACE_HEADER) + "\n")
            for t, x, y, h, s in zip(
                self.t,
                self.x * self.cell_m,
                self.y * self.cell_m,
                self.heading,
                self.state,
                strict=True,
            ):
                name = state_names[s] if state_names else str(int(s))
                fh.write(f"{t:.2f},{x:.5f},{y:.5f},{h:.5f},{name}\n")


@dataclass(frozen=True)
class RunResult:
    """What one run measured."""

    coverage: float
    covered_cells: int
    floor_cells: int
    events: dict[str, int]
    transitions: int
    ticks: int
    seed: int
    start: StartPose
    trajectory: Trajectory | None = None
    covered: npt.NDArray[np.bool_] | None = None
    """The covered cells as a grid, when asked for (``keep_covered``)."""

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures of the run (no trajectory)."""
        return {
            "coverage": self.coverage,
            "covered_cells": self.covered_cells,
            "floor_cells": self.floor_cells,
            "events": self.events,
            "transitions": self.transitions,
            "ticks": self.ticks,
            "seed": self.seed,
        }


def start_poses(
    geometry: RoomGeometry, width: int, seeds: Sequence[int]
) -> npt.NDArray[np.float64]:
    """(x, y, heading) of each seed's start: a uniformly random pose in the pose region.

    The draws are those of the stream ``(seed, 0x5EED)`` (``formats.seeds``): ``integers(n)``
    picks the region cell, ``random(2)`` the point in it, ``uniform(-pi, pi)`` the heading,
    computed bit for bit by ``seeding.start_draws`` (numpy's own draws, ``reference.start_pose``,
    cost about 40 us a run; a test holds the two equal).
    """
    if any(seed < 0 for seed in seeds):
        raise ValueError("seeds must be non-negative")
    cells, draws = start_draws(np.asarray(seeds, np.uint64), geometry.start_cells.size)
    row, col = np.divmod(geometry.start_cells[cells], width)
    out = np.empty((len(seeds), 3), np.float64)
    out[:, 0] = col + draws[:, 0]
    out[:, 1] = row + draws[:, 1]
    out[:, 2] = -math.pi + (math.pi - -math.pi) * draws[:, 2]
    return out


def start_pose(geometry: RoomGeometry, width: int, seed: int) -> StartPose:
    """Uniformly random pose in the pose region (a region cell, a point in it, a heading):
    ``start_poses`` of one seed, the same arithmetic on Python floats."""
    if seed < 0:
        raise ValueError("seeds must be non-negative")
    cells, draws = start_draws(np.array([seed], np.uint64), geometry.start_cells.size)
    row, col = divmod(int(geometry.start_cells[cells[0]]), width)
    fx, fy, fh = (float(d) for d in draws[0])
    return StartPose(x=col + fx, y=row + fy, heading=-math.pi + (math.pi - -math.pi) * fh)


@dataclass(frozen=True)
class KernelInputs:
    """Everything a kernel (numba or twin) takes for one run, prepared once per run."""

    geometry: RoomGeometry
    width: int
    machine: CompiledMachine
    start: StartPose
    rng_seed: int
    settings: SimSettings

    @property
    def probe_dist(self) -> float:
        """Bump probe distance from the centre, cells."""
        return _probe_dist(self.settings)

    @property
    def probe_angles(self) -> npt.NDArray[np.float64]:
        """Bump probe angles from the heading, radians."""
        return np.radians(np.array(self.settings.bump_angles_deg, np.float64))

    @property
    def v_max_cells(self) -> float:
        """Maximum speed in cells per second."""
        return _v_max_cells(self.settings)


def _probe_dist(s: SimSettings) -> float:
    return s.bump_distance_radii * s.radius_cells


def _v_max_cells(s: SimSettings) -> float:
    return s.max_speed_m_s / s.cell_m


def _motion(s: SimSettings) -> Motion:
    """The kernels' ``Motion`` of a setting."""
    probe_cos, probe_sin = _probe_cos_sin(s.bump_angles_deg)
    return (
        probe_cos, probe_sin, _probe_dist(s), _v_max_cells(s), s.max_turn_rad_s, s.spiral_speed,
        s.tick_s, s.n_ticks,
    )  # fmt: skip


@lru_cache(maxsize=16)
def _probe_cos_sin(
    angles_deg: tuple[float, ...],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    a = np.radians(np.array(angles_deg, np.float64))
    return np.cos(a), np.sin(a)


def prepare(
    room: Room, machine: Machine | CompiledMachine, seed: int, settings: SimSettings
) -> KernelInputs:
    """Validate and assemble a run's inputs."""
    geometry = room.geometry(settings.radius2_cells)
    compiled = (
        machine
        if isinstance(machine, CompiledMachine)
        else compile_machine(machine, settings.n_bumps, settings.tick_s)
    )
    return KernelInputs(
        geometry=geometry,
        width=room.shape[1],
        machine=compiled,
        start=start_pose(geometry, room.shape[1], seed),
        rng_seed=splitmix64(seed),
        settings=settings,
    )


KernelFn = Callable[
    [KernelInputs, bool],
    tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64], int, int, npt.NDArray[np.float64]],
]


def numba_kernel(
    inp: KernelInputs, record: bool
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64], int, int, npt.NDArray[np.float64]]:
    """Run the numba kernel on prepared inputs: (covered, event counts, n_cov, n_trans, traj)."""
    s, m, g = inp.settings, inp.machine, inp.geometry
    covered = np.zeros(g.fits_flat.size, np.uint8)
    events = np.zeros(m.n_events, np.int64)
    traj = np.zeros((s.n_ticks + 1 if record else 0, 5), np.float64)
    n_cov, n_trans = run_kernel(
        (kernel_grid(g, inp.probe_dist), inp.width, *footprint_offsets(g.radius2, inp.width)),
        inp.start.x, inp.start.y, inp.start.heading,
        m.kernel_arrays, _motion(s), np.array([inp.rng_seed], np.uint64), covered, events, traj,
    )  # fmt: skip
    return covered, events, int(n_cov), int(n_trans), traj


@dataclass(frozen=True)
class MachineTable(MachineColumns):
    """Compiled machines laid end to end, for ``run_batch`` (see its docstring).

    Machine j's states are ``state_ptr[j]:state_ptr[j+1]`` of kinds, v_or_v0 and drive_w, its
    timers ``timer_ptr[j]:timer_ptr[j+1]`` of timer_ticks, its CSR
    ``trans_ptr[ptr_ptr[j]:ptr_ptr[j+1]]`` (pointing into its own
    ``trans_to[to_ptr[j]:to_ptr[j+1]]``), its event count and initial state ``n_events[j]`` and
    ``initial[j]``.
    """

    state_ptr: I64
    timer_ptr: I64
    ptr_ptr: I64
    to_ptr: I64
    n_events: I64
    initial: I64

    @property
    def kernel_arrays(self) -> TableArrays:
        """What ``run_batch`` reads of it (``kernel.TableArrays``)."""
        return (
            self.state_ptr, self.kinds, self.v_or_v0, self.drive_w, self.timer_ptr,
            self.timer_ticks, self.ptr_ptr, self.trans_ptr, self.to_ptr, self.trans_to,
            self.n_events, self.initial,
        )  # fmt: skip

    @classmethod
    def of(cls, machines: Sequence[CompiledMachine]) -> MachineTable:
        """The table of ``machines``, in their order."""

        def ptr(sizes: list[int]) -> npt.NDArray[np.int64]:
            return np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]).astype(np.int64)

        def cat(arrays: list[npt.NDArray[Any]], dtype: type) -> npt.NDArray[Any]:
            return np.ascontiguousarray(np.concatenate(arrays) if arrays else [], dtype=dtype)

        ms = list(machines)
        return cls(
            state_ptr=ptr([m.kinds.size for m in ms]),
            kinds=cat([m.kinds for m in ms], np.int64),
            v_or_v0=cat([m.v_or_v0 for m in ms], np.float64),
            drive_w=cat([m.drive_w for m in ms], np.float64),
            timer_ptr=ptr([m.timer_ticks.size for m in ms]),
            timer_ticks=cat([m.timer_ticks for m in ms], np.int64),
            ptr_ptr=ptr([m.trans_ptr.size for m in ms]),
            trans_ptr=cat([m.trans_ptr for m in ms], np.int64),
            to_ptr=ptr([m.trans_to.size for m in ms]),
            trans_to=cat([m.trans_to for m in ms], np.int64),
            n_events=np.array([m.n_events for m in ms], np.int64),
            initial=np.array([m.initial for m in ms], np.int64),
        )


def simulate_batch(
    room: Room,
    machines: Sequence[CompiledMachine] | MachineTable,
    tasks: Sequence[tuple[int, int]],
    settings: SimSettings = DEFAULT_SETTINGS,
) -> npt.NDArray[np.float64]:
    """Coverage of many runs in one room, in one kernel call: task (j, seed) runs machine j.

    Each run is exactly ``simulate(room, machines[j], seed, settings).coverage``; the batch saves
    the per-run set-up, dispatch and allocation that dominate short runs.
    """
    s = settings
    g = room.geometry(s.radius2_cells)
    width = room.shape[1]
    table = machines if isinstance(machines, MachineTable) else MachineTable.of(machines)
    n = len(tasks)
    seeds = [seed for _, seed in tasks]
    starts = start_poses(g, width, seeds)
    rng_seeds = np.array([splitmix64(seed) for seed in seeds], np.uint64)
    task_machine = np.array([j for j, _ in tasks], np.int64)
    n_cov = np.zeros(n, np.int64)
    run_batch(
        (kernel_grid(g, _probe_dist(s)), width, *footprint_offsets(g.radius2, width)),
        starts, rng_seeds, task_machine, table.kernel_arrays, _motion(s),
        np.zeros(g.fits_flat.size, np.uint8), n_cov,
    )  # fmt: skip
    result: npt.NDArray[np.float64] = n_cov / g.floor_cells
    return result


def simulate(
    room: Room,
    machine: Machine | CompiledMachine,
    seed: int,
    settings: SimSettings = DEFAULT_SETTINGS,
    *,
    trajectory: bool = False,
    keep_covered: bool = False,
    kernel: KernelFn = numba_kernel,
) -> RunResult:
    """Run ``machine`` in ``room`` from the start pose of ``seed``; the same seed, the same run."""
    inp = prepare(room, machine, seed, settings)
    covered, events, n_cov, n_trans, traj = kernel(inp, trajectory)
    floor_cells = inp.geometry.floor_cells
    trj = None
    if trajectory:
        trj = Trajectory(
            t=traj[:, 0].copy(), x=traj[:, 1].copy(), y=traj[:, 2].copy(),
            heading=traj[:, 3].copy(), state=traj[:, 4].astype(np.int64), cell_m=settings.cell_m,
        )  # fmt: skip
    return RunResult(
        coverage=n_cov / floor_cells,
        covered_cells=n_cov,
        floor_cells=floor_cells,
        events={name: int(c) for name, c in zip(inp.machine.event_names, events, strict=True)},
        transitions=n_trans,
        ticks=settings.n_ticks,
        seed=seed,
        start=inp.start,
        trajectory=trj,
        covered=covered.reshape(room.shape).astype(bool) if keep_covered else None,
    )


def warm_up(batch: bool = True) -> None:
    """Load the numba kernels of ``simulate`` (and ``simulate_batch``): a 1 s run in a small box.

    The first call of a kernel in a process loads it from numba's cache, or compiles it on a
    cold cache; a pool worker or a benchmark pays for it here, before its clock starts.
    """
    from simulator.randmachine import random_machines

    free = np.ones((40, 40), bool)
    free[:2] = free[-2:] = False
    free[:, :2] = free[:, -2:] = False
    room, s = Room(free), SimSettings(duration_s=1.0)
    m = random_machines(1, 0)[0]
    simulate(room, m, 0, s)
    if batch:
        simulate_batch(room, [compile_machine(m, s.n_bumps, s.tick_s)], [(0, 0)], s)
