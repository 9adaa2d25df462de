"""The numba kernel of one run, and the small pieces of random number generation it shares.

The model (the Python twin in ``reference.py`` is the same model written plainly):

- positions are continuous, in cells (x along columns, y along rows); the robot's footprint is the
  disk of cells whose centres are within the radius of the centre cell's centre;
- each tick the state's instruction gives (v, w); the pose follows the exact unicycle arc for one
  tick; if the new centre cell is not in the pose region (the disk would overlap an obstacle), the
  translation is not made (the heading still turns) and ``collision`` fires;
- bump sensor i fires when its probe cell (at ``probe_dist`` cells, angle ``probe_angles[i]`` from
  the new heading) is not in the pose region; timer j fires once ``timer_ticks[j]`` ticks have
  passed in the state;
- the candidate set is the union of the targets of every fired event; a non-empty one gives the
  next state uniformly; entering a state restarts its clock;
- coverage stamps only the cells the disk gains when the centre cell moves by one (precomputed
  flat offsets per unit move), the whole disk on a longer jump.

Speed (``fleetrec bench sim`` has the figures, beside a C kernel of the same model): the heading's
sine and cosine are carried from tick to tick (a tick that does not turn costs no trigonometry);
the grid lookups index with unsigned integers (no negative-index fix-up on the hot path: every
index is a cell of the grid by construction); ``run_batch`` runs many runs per call.
The repeated pieces are ``inline="always"`` helpers, so the compiled kernel is as if written out
(measured beside the written-out one: ``docs/results/sim/helpers.md``).

The random numbers are xorshift64*, seeded through splitmix64, so the twin reproduces them exactly.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

MASK64 = (1 << 64) - 1
_SPLIT_GAMMA = 0x9E3779B97F4A7C15
_XS_MULT = 0x2545F4914F6CDD1D

I64 = npt.NDArray[np.int64]
F64 = npt.NDArray[np.float64]

KernelRoom = tuple[npt.NDArray[np.uint8], int, I64, I64, I64]
"""The room as the kernel reads it: (grid, width, disk, edge_ptr, edge). ``grid`` is
``footprint.kernel_grid``'s, flat, ``width`` cells a row: bit 0 set where the centre may be (the
pose region), bit 1 where no bump probe of a centre in that cell can leave it. (disk, edge_ptr,
edge) are ``footprint.footprint_offsets``'s: the disk's flat offsets from its centre, and
``edge[edge_ptr[k]:edge_ptr[k+1]]`` the offsets (from the new centre) that it gains on the unit
move k = (dy + 1) * 3 + (dx + 1)."""

MachineArrays = tuple[I64, F64, F64, I64, I64, I64, int, int]
"""A compiled machine as the kernel reads it: (kinds, v_or_v0, drive_w, timer_ticks, trans_ptr,
trans_to, n_events, initial), ``CompiledMachine``'s fields of those names."""

TableArrays = tuple[I64, I64, F64, F64, I64, I64, I64, I64, I64, I64, I64, I64]
"""Machines laid end to end: (state_ptr, kinds, v_or_v0, drive_w, timer_ptr, timer_ticks,
ptr_ptr, trans_ptr, to_ptr, trans_to, n_events, initial), ``run.MachineTable``'s fields of those
names (its docstring says where machine j's part of each starts)."""

Motion = tuple[F64, F64, float, float, float, float, float, int]
"""What every run of a setting shares: (probe_cos, probe_sin, probe_dist, v_max, w_max,
spiral_speed, dt, n_ticks): the bump probes' directions (cosine and sine from the heading) and
distance in cells, the top speed in cells per second and turn rate in rad/s, a spiral's speed (a
fraction of the top speed), the tick in seconds and the ticks of a run."""


def splitmix64(value: int) -> int:
    """A non-zero 64-bit starting state for xorshift64* from any integer (a run's seed).

    The seed is a run's, named by ``formats.derive_seed``; this only spreads its bits."""
    z = (value + _SPLIT_GAMMA) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    z ^= z >> 31
    return z or _SPLIT_GAMMA


@njit(cache=True, inline="always")
def _next_uniform(state: npt.NDArray[np.uint64]) -> float:
    """Advance xorshift64* held in ``state[0]``; return a uniform float in [0, 1)."""
    x = state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[0] = x
    r = x * np.uint64(_XS_MULT)
    return float(r >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _state_motion(
    kinds: npt.NDArray[np.int64],
    v_or_v0: npt.NDArray[np.float64],
    drive_w: npt.NDArray[np.float64],
    s: int,
    v_max: float,
    w_max: float,
    spiral_speed: float,
) -> tuple[bool, float, float]:
    """State ``s``'s instruction: (is a spiral, v, w); a spiral's w is set tick by tick."""
    spiral = kinds[s] != 0
    v = spiral_speed * v_max if spiral else v_or_v0[s] * v_max
    w = 0.0 if spiral else drive_w[s] * w_max
    return spiral, v, w


@njit(cache=True, inline="always")
def _move(
    x: float, y: float, th: float, sh: float, ch: float, v: float, w: float, dt: float
) -> tuple[float, float, float, float, float]:
    """One tick of the exact unicycle arc: (new x, new y, heading, its sine, its cosine).

    The sine and cosine of the heading are carried from tick to tick: a tick that does not turn
    costs no trigonometry, and one that turns costs one sin and one cos (the same values, bit for
    bit, as computing them afresh: the twin does).
    """
    if w == 0.0:
        return x + v * dt * ch, y + v * dt * sh, th, sh, ch
    th1 = th + w * dt
    s1 = math.sin(th1)
    c1 = math.cos(th1)
    if abs(w) > 1e-12:
        r = v / w
        nx = x + r * (s1 - sh)
        ny = y - r * (c1 - ch)
    else:
        nx = x + v * dt * ch
        ny = y + v * dt * sh
    if th1 > math.pi:
        th1 -= 2.0 * math.pi
        s1 = math.sin(th1)
        c1 = math.cos(th1)
    elif th1 <= -math.pi:
        th1 += 2.0 * math.pi
        s1 = math.sin(th1)
        c1 = math.cos(th1)
    return nx, ny, th1, s1, c1


@njit(cache=True, inline="always")
def _add_targets(
    trans_ptr: npt.NDArray[np.int64],
    trans_to: npt.NDArray[np.int64],
    e: int,
    mark: npt.NDArray[np.int64],
    stamp: int,
    cand: npt.NDArray[np.int64],
    n_cand: int,
) -> int:
    """Add the targets of event slot ``e`` (state * n_events + event) to the candidate set, each
    state once a tick (``mark[t] == stamp``: already in); return the new number of candidates."""
    for k in range(trans_ptr[e], trans_ptr[e + 1]):
        t = trans_to[k]
        if mark[t] != stamp:
            mark[t] = stamp
            cand[n_cand] = t
            n_cand += 1
    return n_cand


@njit(cache=True, inline="always")
def _count_timers(
    event_counts: npt.NDArray[np.int64],
    timer0: int,
    timer_ticks: npt.NDArray[np.int64],
    in_state: int,
) -> None:
    """Timer j fired on every tick of a stay of ``in_state`` ticks from its timer_ticks[j]-th on."""
    for j in range(timer_ticks.shape[0]):
        if in_state >= timer_ticks[j]:
            event_counts[timer0 + j] += in_state - timer_ticks[j] + 1


@njit(cache=True, inline="always")
def _record(
    traj: npt.NDArray[np.float64], tick: int, dt: float, x: float, y: float, th: float, s: int
) -> None:
    """Row ``tick`` of the trajectory: (t, x, y, heading, state)."""
    traj[tick, 0] = tick * dt
    traj[tick, 1] = x
    traj[tick, 2] = y
    traj[tick, 3] = th
    traj[tick, 4] = s


@njit(cache=True)
def run_kernel(
    room: KernelRoom,
    x0: float,
    y0: float,
    th0: float,
    machine: MachineArrays,
    motion: Motion,
    rng: npt.NDArray[np.uint64],
    covered: npt.NDArray[np.uint8],
    event_counts: npt.NDArray[np.int64],
    traj: npt.NDArray[np.float64],
) -> tuple[int, int]:
    """Run ``n_ticks`` ticks; stamp ``covered``, count events; return (covered cells, transitions).

    ``covered`` must be all zero. ``traj`` has n_ticks + 1 rows of (t, x, y, heading, state)
    when recording, or 0 rows.
    """
    grid, width, disk, edge_ptr, edge = room
    kinds, v_or_v0, drive_w, timer_ticks, trans_ptr, trans_to, n_events, initial = machine
    probe_cos, probe_sin, probe_dist, v_max, w_max, spiral_speed, dt, n_ticks = motion
    n_states = kinds.shape[0]
    n_bumps = probe_cos.shape[0]
    n_timers = timer_ticks.shape[0]
    timer0 = 1 + n_bumps
    record = traj.shape[0] > 0
    mark = np.zeros(n_states, np.int64)
    cand = np.zeros(n_states, np.int64)
    # wake[s]: the fewest ticks in s after which a timer with a transition out of s fires (a
    # timer without one only counts, and is counted in bulk when the state is left)
    wake = np.full(n_states, n_ticks + 1, np.int64)
    for q in range(n_states):
        for j in range(n_timers):
            e = q * n_events + timer0 + j
            if trans_ptr[e + 1] > trans_ptr[e] and timer_ticks[j] < wake[q]:
                wake[q] = timer_ticks[j]
    stamp = 1
    x, y, th = x0, y0, th0
    cx, cy = int(x), int(y)
    cell = cy * width + cx
    for k in range(disk.shape[0]):
        covered[np.uint64(cell + disk[k])] = 1
    s = initial
    in_state = 0
    n_trans = 0
    ch, sh = math.cos(th), math.sin(th)
    spiral, v, w = _state_motion(kinds, v_or_v0, drive_w, s, v_max, w_max, spiral_speed)
    wake_s = wake[s]
    for tick in range(n_ticks):
        if record:
            _record(traj, tick, dt, x, y, th, s)
        if spiral:  # a spiral's turn rate falls with the time in the state
            w = v_or_v0[s] / math.sqrt(in_state * dt + 1.0)
            if w > w_max:
                w = w_max
            elif w < -w_max:
                w = -w_max
        nx, ny, th, sh, ch = _move(x, y, th, sh, ch, v, w, dt)
        ncx, ncy = int(nx), int(ny)
        ncell = ncy * width + ncx
        collided = False
        if ncell == cell:
            x, y = nx, ny
        elif grid[np.uint64(ncell)] & 1:
            dx, dy = ncx - cx, ncy - cy
            x, y = nx, ny
            cx, cy, cell = ncx, ncy, ncell
            # stamping is a store per cell, no test (a test per cell mispredicts): the covered
            # cells are counted once, at the end
            if -1 <= dx <= 1 and -1 <= dy <= 1:
                m = (dy + 1) * 3 + (dx + 1)
                for k in range(edge_ptr[m], edge_ptr[m + 1]):
                    covered[np.uint64(cell + edge[k])] = 1
            else:
                for k in range(disk.shape[0]):
                    covered[np.uint64(cell + disk[k])] = 1
        else:
            collided = True
        in_state += 1
        # events -> candidate set (a union: each state counted once), in the order collision,
        # bumps, timers
        stamp += 1
        n_cand = 0
        base = s * n_events
        if collided:
            event_counts[0] += 1
            n_cand = _add_targets(trans_ptr, trans_to, base, mark, stamp, cand, n_cand)
        if (grid[np.uint64(cell)] & 2) == 0:  # else no probe can leave the region
            for b in range(n_bumps):
                dcos = ch * probe_cos[b] - sh * probe_sin[b]
                dsin = sh * probe_cos[b] + ch * probe_sin[b]
                px = int(x + probe_dist * dcos)
                py = int(y + probe_dist * dsin)
                if (grid[np.uint64(py * width + px)] & 1) == 0:
                    event_counts[1 + b] += 1
                    e = base + 1 + b
                    n_cand = _add_targets(trans_ptr, trans_to, e, mark, stamp, cand, n_cand)
        if n_cand > 0 or in_state >= wake_s:  # the fired timers' targets join the candidates
            for j in range(n_timers):
                if in_state >= timer_ticks[j]:
                    e = base + timer0 + j
                    n_cand = _add_targets(trans_ptr, trans_to, e, mark, stamp, cand, n_cand)
        if n_cand > 0:
            _count_timers(event_counts, timer0, timer_ticks, in_state)
            pick = int(_next_uniform(rng) * n_cand)
            if pick >= n_cand:
                pick = n_cand - 1
            s = cand[pick]
            in_state = 0
            n_trans += 1
            spiral, v, w = _state_motion(kinds, v_or_v0, drive_w, s, v_max, w_max, spiral_speed)
            wake_s = wake[s]
    _count_timers(event_counts, timer0, timer_ticks, in_state)  # the last stay's timers
    if record:
        _record(traj, n_ticks, dt, x, y, th, s)
    n_cov = 0
    for k in range(covered.shape[0]):
        n_cov += covered[k]
    return n_cov, n_trans


@njit(cache=True)
def run_batch(
    room: KernelRoom,
    starts: npt.NDArray[np.float64],
    rng_seeds: npt.NDArray[np.uint64],
    task_machine: npt.NDArray[np.int64],
    table: TableArrays,
    motion: Motion,
    covered: npt.NDArray[np.uint8],
    n_cov_out: npt.NDArray[np.int64],
) -> None:
    """Many runs in one call, in one room: run i is machine ``task_machine[i]`` from ``starts[i]``
    = (x, y, heading) with xorshift64* state ``rng_seeds[i]``; its covered cells go to
    ``n_cov_out[i]``; the machines are laid end to end (``TableArrays``). Each run is
    ``run_kernel`` exactly; the batch only saves the per-call dispatch and the allocations of
    many short runs.
    """
    state_ptr, kinds, v_or_v0, drive_w, timer_ptr, timer_ticks = table[:6]
    ptr_ptr, trans_ptr, to_ptr, trans_to, n_events, initial = table[6:]
    max_events = 0
    for j in range(n_events.shape[0]):
        max_events = max(max_events, n_events[j])
    events = np.zeros(max_events, np.int64)
    rng = np.zeros(1, np.uint64)
    traj = np.zeros((0, 5), np.float64)
    for i in range(starts.shape[0]):
        j = task_machine[i]
        covered[:] = 0
        events[:] = 0
        rng[0] = rng_seeds[i]
        n_cov, _ = run_kernel(
            room, starts[i, 0], starts[i, 1], starts[i, 2],
            (kinds[state_ptr[j] : state_ptr[j + 1]], v_or_v0[state_ptr[j] : state_ptr[j + 1]],
             drive_w[state_ptr[j] : state_ptr[j + 1]],
             timer_ticks[timer_ptr[j] : timer_ptr[j + 1]], trans_ptr[ptr_ptr[j] : ptr_ptr[j + 1]],
             trans_to[to_ptr[j] : to_ptr[j + 1]], n_events[j], initial[j]),
            motion, rng, covered, events[: n_events[j]], traj,
        )  # fmt: skip
        n_cov_out[i] = n_cov
