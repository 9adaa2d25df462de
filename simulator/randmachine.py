"""A seeded generator of random state machines covering the behaviours of the paper's Fig. 5.

Machine ``i`` of seed ``s`` is drawn from the stream ``(s, i)`` (``formats.seeds``), so it does
not depend on how many machines are drawn. The distributions (``MachineDistribution``'s defaults):

- **states**: uniform on 1..6.
- **instruction**: ``spiral`` with probability 0.35, else ``drive``.
  - drive ``v``: forward with probability 0.75, |v| ~ U(0.2, 1); backward otherwise.
  - drive ``w``: 0 (straight) with probability 0.2, else sign uniform and |w| log-uniform on
    [10^-2.5, 1] (from near-straight lines and wide arcs of radius v/w to tight turns and spins).
  - spiral ``v0``: sign uniform, |v0| ~ U(0.8, 4) rad/s; arm spacing pi v / v0^2 runs from about
    1.7 m down to 7 cm at full speed (v0 = 1.8 lays arms one robot diameter apart).
- **timers**: uniform on 0..3 timers, durations log-uniform on [0.2, 30] s.
- **transitions**: for each (state, event) pair, a transition with probability 0.6 for
  ``collision``, 0.3 for each bump sensor, 0.5 for each timer; its targets are one state
  (probability 0.7) or two distinct states, drawn uniformly from all states (itself included).

About a third of random machines barely move (spinning, or pinned to a wall with no way out); the
library, the best of many, is unaffected. Parameters are rounded to 4 decimals so that the JSON
documents round-trip exactly.

Speed: a build draws 140,000 candidates, so a machine is drawn as its document and validated in
one call (pydantic's core checks the nested models faster than a model made per state, timer and
transition; ``model_construct``, without checks, was slower still), and ``distinct`` takes the
targets of a transition with numpy's own draws for ``Generator.choice(n, k, replace=False)`` at
a fraction of its cost: the same machines, bit for bit (tests).
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from formats import Machine, stream

N_BUMPS_DEFAULT = 3


Unit = Annotated[float, Field(ge=0, le=1)]
"""A probability, or a fraction of the top speed: from 0 to 1."""
Duration = Annotated[float, Field(gt=0)]
"""Seconds, more than none."""


class MachineDistribution(BaseModel):
    """The distributions the random machines are drawn from (see the module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    min_states: int = Field(1, ge=1)
    max_states: int = Field(6, ge=1)
    p_spiral: Unit = 0.35
    p_forward: Unit = 0.75
    min_speed: Unit = 0.2
    p_straight: Unit = 0.2
    log10_min_turn: float = Field(-2.5, le=0)
    min_v0: float = Field(0.8, ge=0)
    max_v0: float = Field(4.0, ge=0, le=12)
    max_timers: int = Field(3, ge=0, le=16)
    min_timer_s: Duration = 0.2
    max_timer_s: Duration = 30.0
    p_collision: Unit = 0.6
    p_bump: Unit = 0.3
    p_timer: Unit = 0.5
    p_two_targets: Unit = 0.3
    n_bumps: int = Field(N_BUMPS_DEFAULT, ge=0)


DEFAULT_DISTRIBUTION = MachineDistribution()


def _sign(rng: np.random.Generator, p_plus: float = 0.5) -> float:
    return 1.0 if rng.random() < p_plus else -1.0


def _r4(x: float) -> float:
    return round(float(x), 4)


def distinct(rng: np.random.Generator, n: int, k: int) -> list[int]:
    """``list(rng.choice(n, size=k, replace=False))`` for k <= 2, with the same draws.

    numpy draws a small sample by Floyd's algorithm (for j = n-k .. n-1, a uniform value in
    0..j, or j itself if that value was taken), each value by Lemire's rejection on 32-bit
    draws as ``integers`` does, then shuffles it (for i = k-1 .. 1, swap i with a uniform
    value in 0..i). A test holds the two equal, and the draws after them.
    """
    if k == 1:
        return [int(rng.integers(0, n))]
    if k != 2:
        raise ValueError(f"distinct draws one or two values, not {k}")
    first = int(rng.integers(0, n - 1))
    second = int(rng.integers(0, n))
    out = [first, n - 1 if second == first else second]
    if int(rng.integers(0, 2)) == 0:  # the shuffle: swap 1 with a value in 0..1
        out.reverse()
    return out


def _instruction(rng: np.random.Generator, d: MachineDistribution) -> dict[str, Any]:
    """One random instruction, as its document."""
    if rng.random() < d.p_spiral:
        return {"kind": "spiral", "v0": _r4(_sign(rng) * rng.uniform(d.min_v0, d.max_v0))}
    v = rng.uniform(d.min_speed, 1.0) * _sign(rng, d.p_forward)
    w = (
        0.0
        if rng.random() < d.p_straight
        else _sign(rng) * 10.0 ** rng.uniform(d.log10_min_turn, 0)
    )
    return {"kind": "drive", "v": _r4(v), "w": _r4(w)}


def random_machine(
    rng: np.random.Generator, dist: MachineDistribution = DEFAULT_DISTRIBUTION
) -> Machine:
    """Draw one machine from ``dist`` with ``rng`` (drawn as a document, validated once)."""
    d = dist
    n_states = int(rng.integers(d.min_states, max(d.min_states, d.max_states) + 1))
    names = [f"s{i}" for i in range(n_states)]
    states = [{"name": n, "instruction": _instruction(rng, d)} for n in names]
    n_timers = int(rng.integers(0, d.max_timers + 1))
    lo, hi = math.log(d.min_timer_s), math.log(max(d.min_timer_s, d.max_timer_s))
    timers = [
        {"name": f"t{i}", "seconds": max(_r4(math.exp(rng.uniform(lo, hi))), 0.0001)}
        for i in range(n_timers)
    ]
    events = [("collision", d.p_collision)]
    events += [(f"bump{i}", d.p_bump) for i in range(d.n_bumps)]
    events += [(f"t{i}", d.p_timer) for i in range(n_timers)]
    transitions = []
    for src in names:
        for ev, p in events:
            if rng.random() >= p:
                continue
            k = 2 if (n_states > 1 and rng.random() < d.p_two_targets) else 1
            to = [names[i] for i in distinct(rng, n_states, k)]
            transitions.append({"from": src, "on": ev, "to": to})
    return Machine.model_validate(
        {"states": states, "initial": names[0], "timers": timers, "transitions": transitions}
    )


def random_machines(
    count: int, seed: int, start: int = 0, dist: MachineDistribution = DEFAULT_DISTRIBUTION
) -> list[Machine]:
    """Machines ``start .. start+count-1`` of ``seed``."""
    return [random_machine(stream(seed, i), dist) for i in range(start, start + count)]
