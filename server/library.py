"""The library and the rating matrix R as the recommender sees them, loaded from SQL.

R holds the build's ratings of the training rooms and, once a fleet room has measured at least
``fleet_join_min`` machines, that room's measured means as a partial row: the database learns
from its fleet. A server process reads the training part once and rebuilds R with the fleet's
part, in the background, once its library is older than ``library_ttl_s``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, Engine, func, select

from server.db.models import Machine, Rating, Room, Trial
from server.recommend.base import Strategy
from server.recommend.knn import KnnPredictor
from server.recommend.strategies import make_strategy
from server.settings import Settings


@dataclass(frozen=True)
class Library:
    """Library machine ids (columns of R, in id order), R and its kNN predictor."""

    machine_ids: tuple[int, ...]
    column: dict[int, int]
    R: npt.NDArray[np.float64]
    predictor: KnnPredictor
    fleet_rows: int
    loaded_at: float
    _strategies: dict[tuple[str, tuple[tuple[str, float], ...]], Strategy[Any]] = field(
        default_factory=dict, repr=False, compare=False
    )

    def strategy(self, name: str, params: dict[str, float]) -> Strategy[Any]:
        """The strategy ``name`` with ``params`` on this R, built once (it keeps no state)."""
        key = (name, tuple(sorted(params.items())))
        built = self._strategies.get(key)
        if built is None:
            built = self._strategies[key] = make_strategy(name, self.predictor, **params)
        return built


@dataclass(frozen=True)
class TrainingMatrix:
    """The build's part of R: library machine ids and the training rooms' ratings (fixed)."""

    machine_ids: tuple[int, ...]
    column: dict[int, int]
    room_ids: tuple[int, ...]
    R: npt.NDArray[np.float64]
    """Training rooms (rows, in ``room_ids`` order) x library machines; NaN where missing."""


def load_training(conn: Connection) -> TrainingMatrix:
    """The library and the training ratings, as the build stored them."""
    ids = tuple(
        int(i)
        for i in conn.execute(
            select(Machine.id).where(Machine.in_library.is_(True)).order_by(Machine.id)
        ).scalars()
    )
    column = {m: j for j, m in enumerate(ids)}
    rooms = [
        int(r)
        for r in conn.execute(select(Room.id).where(Room.split == "train").order_by(Room.id))
        .scalars()
    ]  # fmt: skip
    row = {r: a for a, r in enumerate(rooms)}
    R = np.full((len(rooms), len(ids)), np.nan)
    q = (
        select(Rating.room_id, Rating.machine_id, Rating.coverage)
        .join(Room, Room.id == Rating.room_id)
        .where(Room.split == "train")
    )
    for room_id, machine_id, cov in conn.execute(q):
        j = column.get(int(machine_id))
        if j is not None:
            R[row[int(room_id)], j] = cov
    return TrainingMatrix(ids, column, tuple(rooms), R)


def load_library(
    conn: Connection, settings: Settings, training: TrainingMatrix | None = None
) -> Library:
    """R = the training ratings and the means of fleet rooms that measured enough machines."""
    train = training if training is not None else load_training(conn)
    fleet: dict[int, dict[int, float]] = {}
    means = (
        select(Trial.room_id, Trial.machine_id, func.avg(Trial.coverage))
        .join(Room, Room.id == Trial.room_id)
        .where(Room.split == "fleet")
        .group_by(Trial.room_id, Trial.machine_id)
    )
    for room_id, machine_id, mean in conn.execute(means):
        if int(machine_id) in train.column:
            fleet.setdefault(int(room_id), {})[int(machine_id)] = float(mean)
    joined = [m for m in fleet.values() if len(m) >= settings.fleet_join_min]
    extra = np.full((len(joined), len(train.machine_ids)), np.nan)
    for a, cells in enumerate(joined):
        for m, v in cells.items():
            extra[a, train.column[m]] = v
    R = np.vstack([train.R, extra]) if joined else train.R
    if R.size == 0:
        R = np.full((1, max(1, len(train.machine_ids))), np.nan)
    predictor = KnnPredictor(R, settings.knn_k, settings.min_overlap, scale=settings.scale_rooms)
    return Library(train.machine_ids, train.column, R, predictor, len(joined), time.monotonic())


class LibraryCache:
    """One process's library; once older than the settings' TTL it is reloaded in the background.

    The first load happens on the first request; later reloads run on a thread of their own, on
    a connection of their own, while requests go on with the library they have.
    """

    def __init__(self, engine: Engine, settings: Settings) -> None:
        self.engine, self.settings = engine, settings
        self._lock = threading.Lock()
        self._library: Library | None = None
        self._training: TrainingMatrix | None = None
        self._reloading = False

    def _load(self) -> Library:
        with self.engine.connect() as conn:
            if self._training is None:  # the build's ratings do not change: read them once
                self._training = load_training(conn)
            return load_library(conn, self.settings, self._training)

    def _reload(self) -> None:
        try:
            self._library = self._load()
        finally:
            self._reloading = False

    def get(self) -> Library:
        """The current library (a stale one starts a reload and is still returned)."""
        lib = self._library
        if lib is None:
            with self._lock:
                if self._library is None:
                    self._library = self._load()
                return self._library
        if time.monotonic() - lib.loaded_at >= self.settings.library_ttl_s:
            with self._lock:
                start = not self._reloading
                self._reloading = True
            if start:
                if self.settings.library_ttl_s <= 0:
                    self._reload()  # no TTL: always current (tests)
                    return self._library or lib
                threading.Thread(target=self._reload, name="library-reload", daemon=True).start()
        return lib

    def invalidate(self) -> None:
        """Forget the library and the training matrix (after an operator uploads machines)."""
        self._library = None
        self._training = None
