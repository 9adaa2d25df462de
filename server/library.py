"""The library and the rating matrix R as the recommender sees them, loaded from SQL.

R holds the build's ratings of the training rooms and, once a fleet room has measured at least
``fleet_join_min`` machines (``fleet_rows``, the one joining rule), that room's measured means
as a partial row: the database learns from its fleet. A server process reads the training part
(its ratings and its rooms' map features) once and rebuilds R with the fleet's part, in the
background, once its library is older than ``library_ttl_s``; a rebuild that finds R unchanged
keeps the library it had (its predictor and built strategies). The fleet's part is read from
``room_machine_stats`` (kept at report time), so a reload costs O(fleet rooms x machines
measured), whatever the number of trials.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import anyio.to_thread
import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, Engine, bindparam, select
from sqlalchemy.ext.asyncio import AsyncConnection

from formats import FEATURE_NAMES, features_from_json
from recommend import KnnPredictor, RecommenderConfig, Strategy, build_strategy
from server.db import Machine, Rating, Room, RoomMachineStats
from server.settings import Settings

log = logging.getLogger("fleetrec.server")

_FEATURES = select(Room.features).where(Room.id == bindparam("room_id"))


@dataclass(frozen=True)
class Library:
    """Library machine ids (columns of R, in id order), R and its kNN predictor."""

    machine_ids: tuple[int, ...]
    column: dict[int, int]
    R: npt.NDArray[np.float64]
    predictor: KnnPredictor
    config: RecommenderConfig
    own_row: dict[int, int]
    """Row of R of each fleet room that has joined it, by room id."""
    loaded_at: float
    _strategies: dict[tuple[str, tuple[tuple[str, Any], ...]], Strategy[Any]] = field(
        default_factory=dict, repr=False, compare=False
    )
    _maps: dict[int, npt.NDArray[np.float64] | None] = field(
        default_factory=dict, repr=False, compare=False
    )

    def room_features(self, conn: Connection, room_id: int) -> npt.NDArray[np.float64] | None:
        """A room's map features (stored once with the room, so read once per library)."""
        if room_id not in self._maps:
            text = conn.execute(_FEATURES, {"room_id": room_id}).scalar_one_or_none()
            self._maps[room_id] = features_from_json(text)
        return self._maps[room_id]

    async def room_features_async(
        self, conn: AsyncConnection, room_id: int
    ) -> npt.NDArray[np.float64] | None:
        """``room_features`` on the hot path's asyncio connection (the same cache)."""
        if room_id not in self._maps:
            text = (await conn.execute(_FEATURES, {"room_id": room_id})).scalar_one_or_none()
            self._maps[room_id] = features_from_json(text)
        return self._maps[room_id]

    @property
    def fleet_rows(self) -> int:
        """Fleet rooms in R."""
        return len(self.own_row)

    def strategy(self, name: str, overrides: dict[str, Any] | None = None) -> Strategy[Any]:
        """Strategy ``name`` on this R with the configuration (and a room's overrides), built once.

        A strategy keeps no state, so one instance serves every room with the same parameters.
        """
        key = (name, tuple(sorted((overrides or {}).items())))
        built = self._strategies.get(key)
        if built is None:
            built = build_strategy(name, self.config, self.predictor, overrides)
            self._strategies[key] = built
        return built


@dataclass(frozen=True)
class TrainingMatrix:
    """The build's part of R: library machine ids and the training rooms' ratings (fixed)."""

    machine_ids: tuple[int, ...]
    column: dict[int, int]
    room_ids: tuple[int, ...]
    R: npt.NDArray[np.float64]
    """Training rooms (rows, in ``room_ids`` order) x library machines; NaN where missing."""


def load_training(conn: Connection, split: str = "train") -> TrainingMatrix:
    """The library and the training ratings (or another split's), as the build stored them."""
    ids = tuple(
        int(i)
        for i in conn.execute(
            select(Machine.id).where(Machine.in_library.is_(True)).order_by(Machine.id)
        ).scalars()
    )
    column = {m: j for j, m in enumerate(ids)}
    rooms = [
        int(r)
        for r in conn.execute(select(Room.id).where(Room.split == split).order_by(Room.id))
        .scalars()
    ]  # fmt: skip
    row = {r: a for a, r in enumerate(rooms)}
    R = np.full((len(rooms), len(ids)), np.nan)
    q = (
        select(Rating.room_id, Rating.machine_id, Rating.coverage)
        .join(Room, Room.id == Rating.room_id)
        .where(Room.split == split)
    )
    for room_id, machine_id, cov in conn.execute(q):
        j = column.get(int(machine_id))
        if j is not None:
            R[row[int(room_id)], j] = cov
    return TrainingMatrix(ids, column, tuple(rooms), R)


def fleet_rows(
    means: dict[int, npt.NDArray[np.float64]], config: RecommenderConfig
) -> dict[int, npt.NDArray[np.float64]]:
    """The joining rule: the fleet rooms (id -> measured means, NaN where unmeasured) in R."""
    return {r: m for r, m in means.items() if int(np.isfinite(m).sum()) >= config.fleet_join_min}


FLEET_SUMS = (
    select(RoomMachineStats.room_id, RoomMachineStats.machine_id, RoomMachineStats.n,
           RoomMachineStats.total)
    .join(Room, Room.id == RoomMachineStats.room_id)
    .where(Room.split == "fleet")
)  # fmt: skip
"""Every fleet room's count and sum per machine, from the aggregates kept at report time (the
means are taken here, not in SQL: PostgreSQL refuses a division whose result underflows)."""


def fleet_means(conn: Connection, column: dict[int, int]) -> dict[int, npt.NDArray[np.float64]]:
    """Per fleet room with trials: its measured mean of each library machine (NaN: none)."""
    out: dict[int, npt.NDArray[np.float64]] = {}
    for room_id, machine_id, n, total in conn.execute(FLEET_SUMS):
        j = column.get(int(machine_id))
        if j is not None:
            row = out.get(int(room_id))
            if row is None:
                row = out[int(room_id)] = np.full(len(column), np.nan)
            row[j] = float(total) / int(n)
    return out


def rooms_features(conn: Connection, room_ids: list[int]) -> npt.NDArray[np.float64]:
    """The map features of the rooms ``room_ids``, in that order (NaN rows: no map)."""
    row = {r: a for a, r in enumerate(room_ids)}
    out = np.full((len(room_ids), len(FEATURE_NAMES)), np.nan)
    if not room_ids:
        return out
    q = select(Room.id, Room.features).where(Room.features.is_not(None))
    if len(room_ids) <= FEATURES_BY_ID:
        q = q.where(Room.id.in_(room_ids))
    for room_id, text in conn.execute(q):
        a, values = row.get(int(room_id)), features_from_json(text)
        if a is not None and values is not None:
            out[a] = values
    return out


FEATURES_BY_ID = 500
"""Up to this many rooms, their features are asked for by id; more, every room's are read."""


def load_library(
    conn: Connection,
    settings: Settings,
    training: TrainingMatrix | None = None,
    train_features: npt.NDArray[np.float64] | None = None,
    previous: Library | None = None,
) -> Library:
    """R = the training ratings and the means of the fleet rooms the joining rule admits.

    ``training`` and ``train_features`` (``rooms_features`` of its rooms), when given, are the
    build's part, read once by the caller: only the fleet's part is read here. If R is the
    ``previous`` library's, that library is kept (its predictor and built strategies), renewed.
    """
    config = settings.recommender
    train = training if training is not None else load_training(conn)
    config.check_library(len(train.machine_ids))
    joined = fleet_rows(fleet_means(conn, train.column), config)
    own_row = {r: train.R.shape[0] + a for a, r in enumerate(sorted(joined))}
    R = np.vstack([train.R, *(joined[r][None, :] for r in sorted(joined))]) if joined else train.R
    if (
        previous is not None
        and previous.own_row == own_row
        and previous.machine_ids == train.machine_ids
        and np.array_equal(previous.R, R, equal_nan=True)
    ):
        return dataclasses.replace(previous, loaded_at=time.monotonic())
    if R.size == 0:
        R = np.full((1, max(1, len(train.machine_ids))), np.nan)
    predictor = config.predictor(R)
    if train_features is None:
        train_features = rooms_features(conn, list(train.room_ids))
    features = np.vstack([train_features, rooms_features(conn, sorted(joined))])
    if features.shape[0] == R.shape[0] and not np.isnan(features).all():
        predictor.room_features = features
    return Library(train.machine_ids, train.column, R, predictor, config, own_row, time.monotonic())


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
        self._train_features: npt.NDArray[np.float64] | None = None
        self._reloading = False

    def _load(self) -> Library:
        with self.engine.connect() as conn:
            if self._training is None:  # the build's rooms do not change: read them once
                self._training = load_training(conn)
                self._train_features = rooms_features(conn, list(self._training.room_ids))
            return load_library(
                conn, self.settings, self._training, self._train_features, self._library
            )

    def _reload(self) -> None:
        try:
            self._library = self._load()
        except Exception:  # a failed reload keeps the library it had; the next request retries
            log.exception("the library's reload failed; requests go on with the one loaded before")
        finally:
            self._reloading = False

    async def current(self) -> Library:
        """``get()`` for coroutines: a load that must wait (the first one, or every one without
        a TTL) runs on a worker thread, never on the event loop."""
        lib = self._library
        if lib is None or self.settings.library_ttl_s <= 0:
            return await anyio.to_thread.run_sync(self.get)
        return self.get()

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
