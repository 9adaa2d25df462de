"""The API's world: a seeded database (a small library and R), its tokens, an in-process client."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from fastapi.testclient import TestClient
from sqlalchemy import Engine, func, select

from fleetrec.experiment.trials import run_room
from recommend.base import Strategy
from recommend.config import RecommenderConfig, build_strategy
from server.db.engine import create_db_engine
from server.db.migrate import upgrade
from server.db.models import Machine, Room, Token, TokenRoom, Trial
from server.services.tokens import create_token
from tests.factories import synthetic_library

N_TRAIN, N_MACHINES = 40, 10
TRIALS = 12
"""Trials of each sequence the served-is-evaluated tests compare."""


def coverage_of(arm: int, t: int) -> float:
    """A deterministic outcome: each machine its own level, varying with the trial."""
    return round(0.2 + 0.05 * (arm % 7) + 0.01 * ((arm * 3 + t) % 5), 6)


SERVED_CONFIG = RecommenderConfig(fleet_join_min=10_000, seed=7)
"""The recommender of the ``served`` app (no fleet room joins R), and of its offline twin."""


@dataclass(frozen=True)
class Served:
    """The app on a seeded database (the ``served`` fixture): an operator, R and the library."""

    client: TestClient
    op: dict[str, str]
    R: np.ndarray
    machine_ids: tuple[int, ...]

    @property
    def column(self) -> dict[int, int]:
        """Each machine's column of R."""
        return {m: j for j, m in enumerate(self.machine_ids)}

    def add_room(self, room: str, strategy: str) -> str:
        """Register ``room`` with ``strategy``; its name."""
        body = {"room_id": room, "strategy": strategy}
        assert self.client.post("/rooms", json=body, headers=self.op).status_code == 201
        return room

    def offline(self, strategy: str) -> Strategy[Any]:
        """The experiment's ``strategy`` on the same R and recommender."""
        return build_strategy(strategy, SERVED_CONFIG, SERVED_CONFIG.predictor(self.R))

    def offline_arms(self, strategy: Strategy[Any], room: str) -> list[int]:
        """The experiment's ``run_room`` of ``strategy`` in ``room``: the column of each trial."""
        _, arms = run_room(
            strategy, SERVED_CONFIG, room, len(self.machine_ids), TRIALS, coverage_of
        )
        return [int(a) for a in arms]


def seed_database(engine: Engine, seed: int = 0) -> None:
    """Training rooms with a low-rank R over a small library of random machines."""
    synthetic_library(engine, rooms=N_TRAIN, machines=N_MACHINES, seed=seed)


@dataclass(frozen=True)
class Tokens:
    """The tokens of a seeded database: an operator's, and a robot's (if it was asked for)."""

    operator: str
    robot: str

    def headers(self, token: str) -> dict[str, str]:
        """Bearer headers for one of the tokens."""
        return {"Authorization": f"Bearer {token}"}


def seed(url: str, robot_rooms: Sequence[str] = ("r1", "r2")) -> Tokens:
    """Upgrade and seed the database at ``url``; an operator token and a robot's for its rooms."""
    engine = create_db_engine(url)
    try:
        upgrade(engine)
        seed_database(engine)
        with engine.begin() as conn:
            operator = create_token(conn=conn, role="operator")
            robot = create_token(conn=conn, role="robot", room_names=list(robot_rooms))
        return Tokens(operator, robot)
    finally:
        engine.dispose()


@dataclass
class World:
    """A client on a seeded database, and its tokens."""

    client: TestClient
    engine: Engine
    operator: str
    robot: str

    def auth(self, token: str) -> dict[str, str]:
        """Headers for a token."""
        return {"Authorization": f"Bearer {token}"}

    @property
    def op(self) -> dict[str, str]:
        """Operator headers."""
        return self.auth(self.operator)

    @property
    def bot(self) -> dict[str, str]:
        """Headers of the robot of rooms r1 and r2."""
        return self.auth(self.robot)


TABLES = (Room, Machine, Token, TokenRoom, Trial)
"""The tables a request could write."""


def counts(w: World) -> dict[str, int]:
    """Rows of every table a request could write (to check that a refusal wrote nothing)."""
    with w.engine.connect() as conn:
        return {
            t.__tablename__: int(conn.execute(select(func.count()).select_from(t)).scalar_one())
            for t in TABLES
        }


JSON = dict[str, Any]


def recommend(w: World, room: str = "r1") -> JSON:
    """POST /recommend as the robot of r1 and r2, which must answer a decision (200)."""
    r = w.client.post("/recommend", json={"room_id": room}, headers=w.bot)
    assert r.status_code == 200, r.text
    body: JSON = r.json()
    return body
