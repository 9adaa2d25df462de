"""State machines as the kernel runs them: a machine document compiled to contiguous arrays.

The document's model, validation and JSON Schema are ``formats.machine``'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from formats import (
    Drive,
    Machine,
    MachineError,
)

if TYPE_CHECKING:
    from simulator.kernel import F64, I64, MachineArrays

DRIVE, SPIRAL = 0, 1
"""Instruction kinds as the kernel knows them."""


@dataclass(frozen=True)
class MachineColumns:
    """The arrays of a compiled machine, and of a table of them (``run.MachineTable``) laid end to
    end: per state, per timer and per transition."""

    kinds: I64
    """Per state: ``DRIVE`` or ``SPIRAL``."""
    v_or_v0: F64
    """Per state: a drive's ``v`` (fraction of the top speed), a spiral's ``v0`` (rad/s)."""
    drive_w: F64
    """Per state: a drive's ``w`` (fraction of the top turn rate); 0 for a spiral."""
    timer_ticks: I64
    """Per timer: the ticks in a state after which it fires."""
    trans_ptr: I64
    """Targets of (s, e) are ``trans_to[trans_ptr[s*n_events+e]:trans_ptr[s*n_events+e+1]]``."""
    trans_to: I64
    """The target states of every (state, event), where ``trans_ptr`` points."""


@dataclass(frozen=True)
class CompiledMachine(MachineColumns):
    """A machine as contiguous arrays for the kernel; transitions in CSR form by (state, event)."""

    n_events: int
    initial: int
    event_names: tuple[str, ...]
    state_names: tuple[str, ...]

    @property
    def kernel_arrays(self) -> MachineArrays:
        """What the kernel reads of it (``kernel.MachineArrays``)."""
        return (
            self.kinds, self.v_or_v0, self.drive_w, self.timer_ticks, self.trans_ptr,
            self.trans_to, self.n_events, self.initial,
        )  # fmt: skip


def compile_machine(machine: Machine, n_bumps: int, tick_s: float) -> CompiledMachine:
    """Arrays for the kernel; refuses bump events the robot (``n_bumps`` sensors) does not have."""
    names = [s.name for s in machine.states]
    index = {n: i for i, n in enumerate(names)}
    events = machine.event_names(n_bumps)
    ev_index = {e: i for i, e in enumerate(events)}
    n_s, n_e = len(names), len(events)
    kinds = np.zeros(n_s, np.int64)
    v_or_v0 = np.zeros(n_s, np.float64)
    drive_w = np.zeros(n_s, np.float64)
    for i, st in enumerate(machine.states):
        ins = st.instruction
        if isinstance(ins, Drive):
            kinds[i], v_or_v0[i], drive_w[i] = DRIVE, ins.v, ins.w
        else:
            kinds[i], v_or_v0[i] = SPIRAL, ins.v0
    targets: list[list[set[int]]] = [[set() for _ in range(n_e)] for _ in range(n_s)]
    for i, tr in enumerate(machine.transitions):
        if tr.on not in ev_index:
            raise MachineError(
                f"transitions[{i}].on: {tr.on!r} but the robot has {n_bumps} bump sensors "
                f"(bump0..bump{n_bumps - 1})"
            )
        targets[index[tr.from_]][ev_index[tr.on]].update(index[t] for t in tr.to)
    ptr = [0]
    to: list[int] = []
    for s in range(n_s):
        for e in range(n_e):
            to.extend(sorted(targets[s][e]))
            ptr.append(len(to))
    # A timer of d seconds fires from the first tick at which d seconds have passed in the state.
    timer_ticks = np.array(
        [max(1, int(np.ceil(t.seconds / tick_s - 1e-9))) for t in machine.timers], np.int64
    )
    return CompiledMachine(
        kinds=kinds,
        v_or_v0=v_or_v0,
        drive_w=drive_w,
        timer_ticks=timer_ticks,
        trans_ptr=np.array(ptr, np.int64),
        trans_to=np.array(to, np.int64),
        n_events=n_e,
        initial=index[machine.initial],
        event_names=tuple(events),
        state_names=tuple(names),
    )
