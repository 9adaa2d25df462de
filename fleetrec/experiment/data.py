"""What the experiment reads from a built database: R, the test bank, grids and machines."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sqlalchemy import Engine, select

from fleetrec.build import store
from fleetrec.build.params import BuildParams
from formats import FEATURE_NAMES, UserError, features_from_json
from server import load_training
from server.db import BankRun, Machine, Room


class ExperimentDataError(UserError):
    """The database lacks what the experiment needs."""


@dataclass(frozen=True)
class ExperimentData:
    """The library, the training matrix and every test room's bank of runs."""

    params: BuildParams
    machine_ids: tuple[int, ...]
    machine_docs: tuple[str, ...]
    train_ids: tuple[int, ...]
    R: npt.NDArray[np.float64]
    """Training rooms x library machines; NaN where a rating is missing."""
    test_ids: tuple[int, ...]
    test_names: tuple[str, ...]
    bank: npt.NDArray[np.float64]
    """Test rooms x library machines x bank runs."""
    train_features: npt.NDArray[np.float64] | None = None
    """The training rooms' map features (rows of R, NaN: no map), None if no room has any."""
    test_features: npt.NDArray[np.float64] | None = None
    """The test rooms' map features (NaN rows: no map), None if no room has any."""

    @property
    def cov_o(self) -> npt.NDArray[np.float64]:
        """Per test room: the mean coverage of the library's best machine (from the bank)."""
        return np.asarray(self.bank.mean(axis=2).max(axis=1))


def load_experiment_data(engine: Engine, test_rooms: int | None = None) -> ExperimentData:
    """Load a complete build; ``test_rooms`` keeps the first N test rooms."""
    with engine.connect() as conn:
        params = store.stored_params(conn)
        if params is None:
            raise ExperimentDataError("the database holds no build: run fleetrec build first")
        lib = conn.execute(
            select(Machine.id, Machine.doc).where(Machine.in_library.is_(True)).order_by(Machine.id)
        ).all()
        training = load_training(conn)
        train = training.room_ids
        tests = conn.execute(
            select(Room.id, Room.name).where(Room.split == "test").order_by(Room.id)
        ).all()
        if not lib or not train or not tests:
            raise ExperimentDataError("the build is incomplete: no library, training or test rooms")
        if test_rooms is not None:
            tests = tests[:test_rooms]
        m_index = training.column
        R = training.R
        t_index = {int(r): a for a, (r, _) in enumerate(tests)}
        bank = np.full((len(tests), len(lib), max(params.bank_runs, 1)), np.nan)
        q2 = select(BankRun.room_id, BankRun.machine_id, BankRun.rep, BankRun.coverage).where(
            BankRun.room_id.in_(list(t_index))
        )
        for room_id, machine_id, rep, cov in conn.execute(q2):
            bank[t_index[room_id], m_index[machine_id], rep] = cov
        stored = dict(conn.execute(select(Room.id, Room.features)).all())
    if np.isnan(bank).any():
        raise ExperimentDataError("the test bank is incomplete: finish the build (fleetrec build)")
    train_features = _features([int(r) for r in train], stored)
    test_features = _features([int(r) for r, _ in tests], stored)
    return ExperimentData(
        params=params,
        machine_ids=tuple(int(m) for m, _ in lib),
        machine_docs=tuple(str(d) for _, d in lib),
        train_ids=tuple(int(r) for r in train),
        R=R,
        test_ids=tuple(int(r) for r, _ in tests),
        test_names=tuple(str(n) for _, n in tests),
        bank=bank,
        train_features=train_features,
        test_features=test_features,
    )


def _features(ids: list[int], stored: dict[int, str | None]) -> npt.NDArray[np.float64] | None:
    """The rooms' map features as rows (NaN where a room has none), None if none has any."""
    out = np.full((len(ids), len(FEATURE_NAMES)), np.nan)
    for a, room_id in enumerate(ids):
        values = features_from_json(stored.get(room_id))
        if values is not None:
            out[a] = values
    return out if np.isfinite(out).any() else None


def room_grids(engine: Engine, ids: tuple[int, ...]) -> dict[int, bytes]:
    """Room bytes by id."""
    with engine.connect() as conn:
        rows = conn.execute(select(Room.id, Room.grid).where(Room.id.in_(list(ids)))).all()
    return {int(i): bytes(g) for i, g in rows if g is not None}
