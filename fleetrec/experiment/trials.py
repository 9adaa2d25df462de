"""Strategies on test rooms, trial by trial: the worker side of the experiment.

A strategy sees only its room's history; it is never told the number of trials. Each trial is
decided by ``recommend.config.decide``, as the server decides it: the same strategy built
from the same configuration, with the same random stream for (room, trial). Each trial's
coverage is drawn from the room's bank of runs of the chosen machine, or comes from a fresh
simulation of it; the keys of both are in ``formats.seeds``. Both are common random numbers:
the k-th trial of a machine in a room gives the same coverage whichever strategy chose it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from formats import Machine, derive_seed, stream
from recommend import RecommenderConfig, RoomHistory, Strategy, build_strategy, decide
from simulator import CompiledMachine, Room, SimSettings, compile_machine, simulate

Outcomes = Literal["bank", "simulate"]


@dataclass(frozen=True)
class StrategySpec:
    """A strategy by name, with parameters: ``neo``, ``neo:c=1``, ``thompson:c=0.01``."""

    label: str
    name: str
    params: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def parse(cls, text: str, defaults: dict[str, Any] | None = None) -> StrategySpec:
        """Parse ``name[:key=value,...]``; numbers become floats or ints."""
        name, _, rest = text.strip().partition(":")
        params: dict[str, Any] = {}
        for item in filter(None, rest.split(",")):
            key, eq, value = item.partition("=")
            if not eq:
                raise ValueError(f"strategy {text!r}: expected key=value, got {item!r}")
            params[key.strip()] = _number(value.strip())
        return cls(label=text.strip(), name=name, params={**(defaults or {}), **params})


def _number(text: str) -> Any:
    try:
        return int(text)
    except ValueError:
        try:
            return float(text)
        except ValueError:
            return text


@dataclass(frozen=True)
class TrialsJob:
    """Every strategy for ``trials`` trials on a batch of test rooms."""

    batch: int
    room_ids: tuple[int, ...]
    banks: npt.NDArray[np.float64]
    grids: tuple[bytes, ...]
    room_names: tuple[str, ...]
    R: npt.NDArray[np.float64]
    recommender: RecommenderConfig
    strategies: tuple[StrategySpec, ...]
    trials: int
    seed: int
    outcomes: Outcomes
    machine_docs: tuple[str, ...]
    settings: SimSettings
    R_features: npt.NDArray[np.float64] | None = None
    """The map features of R's rooms (rows of R), for ``neo-map``; None: no maps."""
    room_features: npt.NDArray[np.float64] | None = None
    """The job's rooms' map features (rows of ``room_ids``), None: no maps."""


@dataclass(frozen=True)
class TrialsResult:
    """Coverage and chosen machine of every trial: arrays (rooms, strategies, trials)."""

    batch: int
    coverage: npt.NDArray[np.float64]
    arms: npt.NDArray[np.int64]


@lru_cache(maxsize=8)
def _library(docs: tuple[str, ...], n_bumps: int, tick_s: float) -> tuple[CompiledMachine, ...]:
    return tuple(compile_machine(Machine.from_json(d), n_bumps, tick_s) for d in docs)


class BankOutcome:
    """A trial's coverage: one of the room's bank runs of the machine, drawn uniformly.

    The k-th trial of machine m takes the run ``order(k)[m]``, where ``order(k)`` is the k-th
    draw of one index per machine from the room's generator: every strategy run on the room sees
    the same run at the same pull of the same machine (common random numbers), so two
    strategies' paired difference carries no draw noise where they chose alike. The draws are
    made as the pulls reach them, so the outcomes do not depend on the number of trials.
    """

    def __init__(self, bank: npt.NDArray[np.float64], rng: np.random.Generator) -> None:
        self.bank = bank
        self.rng = rng
        self.pulls = np.zeros(bank.shape[0], np.int64)
        self.orders: list[npt.NDArray[np.int64]] = []

    def __call__(self, arm: int, t: int) -> float:
        """Coverage of trial ``t`` with machine ``arm``: the run its next pull takes."""
        k = int(self.pulls[arm])
        self.pulls[arm] += 1
        while len(self.orders) <= k:
            draw = self.rng.integers(self.bank.shape[1], size=self.bank.shape[0])
            self.orders.append(np.asarray(draw, dtype=np.int64))
        return float(self.bank[arm, self.orders[k][arm]])


@dataclass(frozen=True)
class SimulatedOutcome:
    """A trial's coverage: a fresh simulation of the machine in the room.

    The k-th trial of machine m is the run of seed ``(seed, "trial", room, m, k)``: the same run
    for every strategy at the same pull of the same machine (common random numbers, as
    ``BankOutcome``).
    """

    room: Room
    library: tuple[CompiledMachine, ...]
    seed: int
    room_id: int
    settings: SimSettings
    pulls: dict[int, int] = field(default_factory=dict)

    def __call__(self, arm: int, t: int) -> float:
        """Coverage of trial ``t`` with machine ``arm``."""
        k = self.pulls.get(arm, 0)
        self.pulls[arm] = k + 1
        seed = derive_seed(self.seed, "trial", self.room_id, arm, k)
        return simulate(self.room, self.library[arm], seed, self.settings).coverage


def run_room(
    strategy: Strategy[Any],
    config: RecommenderConfig,
    room: str,
    n_machines: int,
    trials: int,
    outcome: Any,
    features: npt.NDArray[np.float64] | None = None,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Run one strategy on room ``room`` (whose map has ``features``, if known); ``outcome(arm,
    t)`` gives each trial's coverage."""
    history = RoomHistory(n_machines)
    history.features = features
    cov = np.zeros(trials)
    arms = np.zeros(trials, np.int64)
    for t in range(trials):
        arm = decide(strategy, config, room, t + 1, history).arm
        c = float(outcome(arm, t))
        history.update(arm, c)
        cov[t], arms[t] = c, arm
    return cov, arms


_PREPARED: dict[bytes, list[Strategy[Any]]] = {}
"""A worker's strategies of the last job's R, configuration and specs: the next job of the same
experiment takes them as they are (a strategy keeps nothing of a room; its posterior, kNN and
covariance work per R is done once per worker)."""


def _strategies(job: TrialsJob) -> list[Strategy[Any]]:
    """The job's strategies, built once per worker and experiment."""
    key = hashlib.blake2b(job.R.tobytes(), digest_size=16)
    if job.R_features is not None:
        key.update(job.R_features.tobytes())
    key.update(repr((job.recommender, job.strategies)).encode())
    digest = key.digest()
    if digest not in _PREPARED:
        _PREPARED.clear()
        config = job.recommender
        predictor = config.predictor(job.R)
        predictor.room_features = job.R_features
        _PREPARED[digest] = [
            build_strategy(s.name, config, predictor, s.params) for s in job.strategies
        ]
    return _PREPARED[digest]


def trials_task(job: TrialsJob) -> TrialsResult:
    """Run the job's strategies on its rooms."""
    config = job.recommender
    strategies = _strategies(job)
    n_rooms, n_m = job.banks.shape[:2]
    cov = np.zeros((n_rooms, len(strategies), job.trials))
    arms = np.zeros(cov.shape, np.int64)
    simulated = job.outcomes == "simulate"
    library = (
        _library(job.machine_docs, job.settings.n_bumps, job.settings.tick_s) if simulated else ()
    )
    for a, room_id in enumerate(job.room_ids):
        room = Room.from_bytes(job.grids[a]) if simulated else None
        for s, strategy in enumerate(strategies):
            outcome: BankOutcome | SimulatedOutcome
            if room is None:
                outcome = BankOutcome(job.banks[a], stream(job.seed, room_id, 1))
            else:
                outcome = SimulatedOutcome(room, library, job.seed, room_id, job.settings)
            features = None if job.room_features is None else job.room_features[a]
            cov[a, s], arms[a, s] = run_room(
                strategy, config, job.room_names[a], n_m, job.trials, outcome, features
            )
    return TrialsResult(batch=job.batch, coverage=cov, arms=arms)
