"""The slow, plain Python twin of the kernel: the same model, written to be obviously right.

It indexes the grid in two dimensions, stamps the whole disk on every tick, probes and counts
every timer on every tick, and builds the candidate set as an ordered set; ``start_pose`` draws
a run's start with numpy's own generator. Tests run them beside the numba kernel and
``seeding.start_draws``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from formats import stream
from simulator.footprint import disk_cells
from simulator.kernel import MASK64
from simulator.room import RoomGeometry
from simulator.run import KernelInputs, StartPose


def start_pose(geometry: RoomGeometry, width: int, seed: int) -> StartPose:
    """The start pose as SPEC defines it: the stream ``(seed, 0x5EED)``'s ``integers(n)`` for the
    region cell, ``random(2)`` for the point in it, ``uniform(-pi, pi)`` for the heading."""
    rng = stream(seed, 0x5EED)
    cell = int(geometry.start_cells[rng.integers(geometry.start_cells.size)])
    row, col = divmod(cell, width)
    fx, fy = rng.random(2)
    return StartPose(
        x=col + float(fx), y=row + float(fy), heading=float(rng.uniform(-math.pi, math.pi))
    )


class XorShift64Star:
    """xorshift64*, bit for bit as in the kernel."""

    def __init__(self, state: int) -> None:
        self.state = state & MASK64

    def uniform(self) -> float:
        """A float in [0, 1)."""
        x = self.state
        x ^= x >> 12
        x ^= (x << 25) & MASK64
        x ^= x >> 27
        self.state = x
        r = (x * 0x2545F4914F6CDD1D) & MASK64
        return (r >> 11) * (1.0 / 9007199254740992.0)


def python_kernel(
    inp: KernelInputs, record: bool
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64], int, int, npt.NDArray[np.float64]]:
    """Same signature and results as ``run.numba_kernel``."""
    s, m, g = inp.settings, inp.machine, inp.geometry
    rows, cols = g.region.shape
    region = g.region
    covered = np.zeros((rows, cols), np.uint8)
    disk = disk_cells(g.radius2)
    rng = XorShift64Star(inp.rng_seed)
    events = np.zeros(m.n_events, np.int64)
    n_bumps = s.n_bumps
    traj: list[tuple[float, float, float, float, int]] = []

    def stamp(cx: int, cy: int) -> None:
        for dy, dx in disk:
            covered[cy + dy, cx + dx] = 1

    def fits(px: float, py: float) -> bool:
        return bool(region[int(py), int(px)])

    x, y, th = inp.start.x, inp.start.y, inp.start.heading
    stamp(int(x), int(y))
    state, in_state, n_trans = m.initial, 0, 0
    for tick in range(s.n_ticks):
        traj.append((tick * s.tick_s, x, y, th, state))
        if m.kinds[state] == 0:
            v = m.v_or_v0[state] * inp.v_max_cells
            w = m.drive_w[state] * s.max_turn_rad_s
        else:
            v = s.spiral_speed * inp.v_max_cells
            w = m.v_or_v0[state] / math.sqrt(in_state * s.tick_s + 1.0)
            w = min(max(w, -s.max_turn_rad_s), s.max_turn_rad_s)
        th1 = th + w * s.tick_s
        if abs(w) > 1e-12:  # the exact arc of radius v / w
            nx = x + v / w * (math.sin(th1) - math.sin(th))
            ny = y - v / w * (math.cos(th1) - math.cos(th))
        else:
            nx = x + v * s.tick_s * math.cos(th)
            ny = y + v * s.tick_s * math.sin(th)
        if th1 > math.pi:
            th1 -= 2.0 * math.pi
        elif th1 <= -math.pi:
            th1 += 2.0 * math.pi
        th = th1
        fired: list[int] = []
        if fits(nx, ny):
            x, y = nx, ny
            stamp(int(x), int(y))
        else:
            fired.append(0)
        in_state += 1
        for b, a in enumerate(inp.probe_angles):
            if not fits(
                x + inp.probe_dist * math.cos(th + a), y + inp.probe_dist * math.sin(th + a)
            ):
                fired.append(1 + b)
        for j, ticks in enumerate(m.timer_ticks):
            if in_state >= ticks:
                fired.append(1 + n_bumps + j)
        candidates: dict[int, None] = {}
        for e in fired:
            events[e] += 1
            k = state * m.n_events + e
            for t in m.trans_to[m.trans_ptr[k] : m.trans_ptr[k + 1]]:
                candidates[int(t)] = None
        if candidates:
            options = list(candidates)
            state = options[min(int(rng.uniform() * len(options)), len(options) - 1)]
            in_state = 0
            n_trans += 1
    traj.append((s.n_ticks * s.tick_s, x, y, th, state))
    arr = np.array(traj, np.float64) if record else np.zeros((0, 5))
    return covered.ravel(), events, int(covered.sum()), n_trans, arr
