"""Compiling a machine document to the kernel's arrays."""

from __future__ import annotations

import numpy as np
import pytest

from formats.machine import Machine, MachineError
from simulator.machine import DRIVE, SPIRAL, compile_machine
from tests.factories import drive, machine, spiral


def spec_example(
    bump: str = "bump1", extra: list[tuple[str, str, list[str]]] | None = None
) -> Machine:
    """SPEC's example machine, its second transition on ``bump``."""
    return machine(
        [("sweep", spiral(1.8)), ("escape", drive(-0.5, 0.9))],
        [("sweep", "collision", ["escape"]), ("sweep", bump, ["escape", "sweep"]),
         ("escape", "t0", ["sweep"]), *(extra or [])],
        timers={"t0": 2.5},
    )  # fmt: skip


def test_bump_beyond_the_robots_sensors_is_refused_at_compile() -> None:
    m = spec_example(bump="bump7")
    with pytest.raises(
        MachineError, match=r"transitions\[1\]\.on: 'bump7' but the robot has 3 bump"
    ):
        compile_machine(m, n_bumps=3, tick_s=0.05)
    assert compile_machine(m, n_bumps=8, tick_s=0.05).n_events == 1 + 8 + 1


def test_instructions_are_arrays_by_state() -> None:
    c = compile_machine(spec_example(), n_bumps=3, tick_s=0.05)
    assert list(c.kinds) == [SPIRAL, DRIVE]
    assert list(c.v_or_v0) == [1.8, -0.5]
    assert list(c.drive_w) == [0.0, 0.9]
    assert c.state_names == ("sweep", "escape")


def test_compiled_transitions_are_sets_in_csr_form() -> None:
    m = spec_example(extra=[("sweep", "collision", ["escape", "sweep"])])
    c = compile_machine(m, n_bumps=3, tick_s=0.05)
    assert c.event_names == ("collision", "bump0", "bump1", "bump2", "t0")
    k = 0 * c.n_events + 0  # (sweep, collision): {escape} | {escape, sweep}
    assert list(c.trans_to[c.trans_ptr[k] : c.trans_ptr[k + 1]]) == [0, 1]
    assert list(c.timer_ticks) == [50]
    assert c.trans_ptr.dtype == np.int64
