"""A synthetic world for the strategies: a low-rank rating matrix and noisy held-out rooms."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from recommend import Strategy
from recommend.history import RoomHistory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class World:
    """Training ratings R (one noisy run per cell, some missing) and the test rooms' true means."""

    R: FloatArray
    test_means: FloatArray
    noise_sd: float


def make_world(
    seed: int,
    train_rooms: int = 300,
    test_rooms: int = 20,
    machines: int = 40,
    rank: int = 3,
    noise_sd: float = 0.1,
    missing: float = 0.1,
) -> World:
    """R = sigmoid(U V^T + machine bias) + noise; test rooms are new rows of U, noise-free."""
    rng = np.random.default_rng(seed)
    V = rng.normal(size=(machines, rank))
    bias = rng.normal(-0.3, 0.6, size=machines)
    U = rng.normal(size=(train_rooms + test_rooms, rank))
    truth = 1.0 / (1.0 + np.exp(-(U @ V.T + bias)))
    R = truth[:train_rooms] + rng.normal(0.0, noise_sd, size=(train_rooms, machines))
    R[rng.random(R.shape) < missing] = np.nan
    return World(R, truth[train_rooms:], noise_sd)


def run_regret(strategy: Strategy[Any], world: World, trials: int, seed: int) -> FloatArray:
    """Average accumulated fractional regret per test room after ``trials`` trials.

    Regret uses the chosen machine's true mean (expected regret), not its noisy outcome.
    """
    rng = np.random.default_rng(seed)
    out = np.empty(world.test_means.shape[0])
    for i, theta in enumerate(world.test_means):
        h = RoomHistory(theta.size)
        best = float(theta.max())
        acc = 0.0
        for _ in range(trials):
            arm = strategy.choose(h, rng).arm
            acc += (best - theta[arm]) / best
            h.update(arm, float(theta[arm] + rng.normal(0.0, world.noise_sd)))
        out[i] = acc / trials
    return out
