"""Strategies compared: the fleet's own regret from its trials, and uploaded evaluate results.

The fleet's regret needs each room's cov_o, the true mean coverage of the library's best machine
there. The database holds it for test rooms with a bank of runs (the best machine's mean over its
bank runs, as ``fleetrec evaluate`` reckons it), and so also for fleet rooms whose robot sent the
map of such a test room (``meta.ref`` ``generated:SEED:INDEX`` naming the generated room that a
test room is: ``fleetrec demo``'s fleets). A room counts for the strategy that made all its
decisions (a room whose strategy changed is left out); its trials in decision order give its
average accumulated fractional regret after each trial. The table is taken at a horizon H (by
default the trial count of the median room): over the rooms that reached H, the mean of their
regret at H with its standard error (Table I) and their mean curve up to H (Fig. 6).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import Connection, func, insert, select

from formats import is_label, json_problem, parse_json
from server.db import BankRun, Decision, Evaluation, Room, Trial
from server.errors import InvalidError, NotFoundError


def bank_tag(*, conn: Connection) -> str:
    """What the test rooms' cov_o depend on (the bank of runs), as a cache key."""
    return str(conn.execute(select(func.count()).select_from(BankRun)).scalar_one())


def rooms_tag(*, conn: Connection) -> str:
    """What the fleet rooms' cov_o depend on besides the bank (the rooms), as a cache key."""
    rooms, last = conn.execute(select(func.count(), func.max(Room.id))).one()
    return f"{rooms}-{last or 0}"


def bank_best(*, conn: Connection) -> dict[int, float]:
    """Per test room with a bank of runs, its best machine's mean over its runs (in SQL: a room's
    row, not each machine's)."""
    means = (
        select(BankRun.room_id, func.avg(BankRun.coverage).label("mean"))
        .group_by(BankRun.room_id, BankRun.machine_id)
        .subquery()
    )
    q = select(means.c.room_id, func.max(means.c.mean)).group_by(means.c.room_id)
    return {int(r): float(m) for r, m in conn.execute(q)}


def _generated_ref(meta: str | None) -> str | None:
    """``generated:SEED:INDEX`` of a generated room's stored meta, if it has one."""
    try:
        m = json.loads(meta or "{}")
    except ValueError:
        return None
    if isinstance(m, dict) and isinstance(m.get("seed"), int) and isinstance(m.get("index"), int):
        return f"generated:{m['seed']}:{m['index']}"
    return None


def _sent_ref(meta: str | None) -> str | None:
    try:
        m = json.loads(meta or "{}")
    except ValueError:
        return None
    ref = m.get("ref") if isinstance(m, dict) else None
    return ref if isinstance(ref, str) else None


def oracles(*, conn: Connection, bank: dict[int, float] | None = None) -> dict[int, float]:
    """cov_o by room id: test rooms with a bank, and fleet rooms on such a test room's map
    (``bank``: ``bank_best``'s, if the caller keeps it)."""
    best = dict(bank_best(conn=conn) if bank is None else bank)
    if not best:
        return {}
    by_ref: dict[str, float] = {}
    for room_id, meta in conn.execute(select(Room.id, Room.meta).where(Room.id.in_(list(best)))):
        ref = _generated_ref(meta)
        if ref is not None:
            by_ref[ref] = best[int(room_id)]
    if by_ref:
        fleet = select(Room.id, Room.meta).where(Room.split == "fleet")
        for room_id, meta in conn.execute(fleet):
            ref = _sent_ref(meta)
            if ref is not None and ref in by_ref:
                best[int(room_id)] = by_ref[ref]
    return {r: v for r, v in best.items() if v > 0}


@dataclass(frozen=True)
class FleetRegret:
    """The fleet's regret per strategy at a horizon, over the rooms whose cov_o is known."""

    horizon: int
    strategies: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per strategy: final_regret, stderr, curve (to the horizon), rooms, short (below it)."""
    known: int = 0
    """Rooms whose cov_o is known."""
    counted: int = 0
    """Of those, rooms with trials of one strategy."""
    mixed: int = 0
    """Rooms left out: their decisions came from more than one strategy."""
    trials: tuple[int, int] = (0, 0)
    """The fewest and the most trials of a counted room."""


OVERLAP = 1024
"""Trial ids a refresh of ``FleetTrials`` reads again below the newest it had read: on
PostgreSQL a trial of a lower id can commit after one of a higher id (re-reading is harmless)."""


class FleetTrials:
    """The trials of the rooms whose cov_o is known, kept in memory and brought up to date by
    reading only the trials stored since, and the whole history of a room only when it joins
    the rooms of known cov_o (a console keeps one: its strategies page then costs a read of the
    new trials, not of the fleet's history)."""

    def __init__(self) -> None:
        self.oracle: dict[int, float] = {}
        self.last_id = 0
        self.rooms: dict[int, tuple[set[str], dict[int, float]]] = {}
        """Per room, its decisions' strategies and its coverage by decision trial."""
        self.lock = threading.Lock()

    def refresh(self, conn: Connection, oracle: dict[int, float]) -> FleetTrials:
        """Read the trials of ``oracle``'s rooms stored since the last refresh (every trial of a
        room new to it)."""
        with self.lock:
            added = [r for r in oracle if r not in self.oracle]
            for r in [r for r in self.rooms if r not in oracle]:
                del self.rooms[r]
            old, self.oracle = self.last_id, oracle
            if added:
                self._read(conn, Trial.room_id.in_(added))
            if len(added) < len(oracle):
                self._read(conn, Trial.room_id.in_(list(oracle)), Trial.id > old - OVERLAP)
        return self

    def _read(self, conn: Connection, *where: Any) -> None:
        q = (
            select(Trial.id, Trial.room_id, Decision.strategy, Decision.trial, Trial.coverage)
            .join(Decision, Decision.id == Trial.decision_id)
            .where(*where)
        )
        for trial_id, room_id, strategy, n, coverage in conn.execute(q):
            names, covs = self.rooms.setdefault(int(room_id), (set(), {}))
            names.add(str(strategy))
            covs[int(n)] = float(coverage)
            self.last_id = max(self.last_id, int(trial_id))

    def regret(self, horizon: int | None = None) -> FleetRegret:
        """The fleet's regret per strategy at ``horizon`` (see the module)."""
        with self.lock:
            rooms = {r: (set(n), [c for _, c in sorted(t.items())])
                     for r, (n, t) in sorted(self.rooms.items())}  # fmt: skip
        return _regret(self.oracle, rooms, horizon)


def fleet_regret(
    *, conn: Connection, oracle: dict[int, float], horizon: int | None = None
) -> FleetRegret:
    """Regret per strategy from the trials of the rooms in ``oracle`` (see the module)."""
    return FleetTrials().refresh(conn, oracle).regret(horizon)


def _regret(
    oracle: dict[int, float], rooms: dict[int, tuple[set[str], list[float]]], horizon: int | None
) -> FleetRegret:
    """The regret of the rooms' trials (each room: its strategies, its coverages in order)."""
    if not oracle:
        return FleetRegret(horizon=0)
    counted = {r: (next(iter(n)), c) for r, (n, c) in rooms.items() if len(n) == 1}
    out = FleetRegret(horizon=0, known=len(oracle), counted=len(counted),
                      mixed=len(rooms) - len(counted))  # fmt: skip
    if not counted:
        return out
    lengths = sorted(len(c) for _, c in counted.values())
    h = horizon if horizon is not None else lengths[(len(lengths) - 1) // 2]
    by_strategy: dict[str, list[np.ndarray]] = {}
    short: dict[str, int] = {}
    for r, (name, covs) in counted.items():
        if len(covs) < h:
            short[name] = short.get(name, 0) + 1
            continue
        regret = (oracle[r] - np.asarray(covs[:h])) / oracle[r]
        by_strategy.setdefault(name, []).append(np.cumsum(regret) / np.arange(1, h + 1))
    table: dict[str, dict[str, Any]] = {}
    for name, curves in by_strategy.items():
        c = np.vstack(curves)
        mean = c.mean(axis=0)
        se = float(c[:, -1].std(ddof=1) / np.sqrt(len(c))) if len(c) > 1 else 0.0
        table[name] = {"final_regret": float(mean[-1]), "stderr": se, "rooms": len(c),
                       "short": short.get(name, 0), "curve": mean.tolist()}  # fmt: skip
    for name, n in short.items():
        table.setdefault(name, {"final_regret": None, "stderr": None, "rooms": 0, "short": n,
                                "curve": []})  # fmt: skip
    return FleetRegret(h, table, out.known, out.counted, out.mixed, (lengths[0], lengths[-1]))


@dataclass(frozen=True)
class EvaluationRow:
    """An uploaded result: its label, when, and per strategy its final regret and curve."""

    id: int
    label: str
    uploaded_at: dt.datetime
    trials: int
    rooms: int
    strategies: dict[str, dict[str, Any]]


def _finite(value: object) -> bool:
    """A JSON number (not a boolean) that is finite."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def parse_evaluation(text: str) -> dict[str, Any]:
    """The parts of a ``fleetrec evaluate``/``demo`` result the page shows; 422 naming the field."""
    try:
        doc = parse_json(text)
    except json.JSONDecodeError as exc:
        raise InvalidError(f"not JSON: {json_problem(exc)}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("strategies"), dict):
        raise InvalidError("strategies: missing (a result of fleetrec evaluate or fleetrec demo)")
    out: dict[str, dict[str, Any]] = {}
    for name, s in doc["strategies"].items():
        if not is_label(name) or not name:
            raise InvalidError("strategies: a name of 1 to 128 characters, no control characters")
        if not isinstance(s, dict):
            raise InvalidError(f"strategies.{name}: not an object")
        final, se, curve = s.get("final_regret"), s.get("stderr"), s.get("curve")
        if not _finite(final) or not isinstance(curve, list) or not all(map(_finite, curve)):
            raise InvalidError(f"strategies.{name}: needs final_regret and curve (numbers)")
        if se is not None and not _finite(se):
            raise InvalidError(f"strategies.{name}: stderr is a number, if given")
        out[name[:64]] = {"final_regret": final, "stderr": se, "curve": curve}
    if not out:
        raise InvalidError("strategies: empty")
    trials, rooms = doc.get("trials"), doc.get("rooms")
    return {
        "trials": int(trials) if isinstance(trials, int) else 0,
        "rooms": int(rooms) if isinstance(rooms, int) else 0,
        "strategies": out,
    }


def store_evaluation(*, conn: Connection, text: str, label: str) -> int:
    """Validate and store an uploaded result (the same one twice is stored once); its id."""
    parsed = parse_evaluation(text)
    doc = json.dumps(parsed, separators=(",", ":"))
    sha = hashlib.sha256(doc.encode()).hexdigest()
    found = conn.execute(select(Evaluation.id).where(Evaluation.sha256 == sha)).scalar()
    if found is not None:
        return int(found)
    return int(
        conn.execute(
            insert(Evaluation)
            .values(sha256=sha, label=label[:128], doc=doc)
            .returning(Evaluation.id)
        ).scalar_one()
    )


def evaluations(*, conn: Connection, limit: int = 20) -> list[tuple[int, str, dt.datetime]]:
    """Uploaded results, newest first: (id, label, uploaded)."""
    q = select(Evaluation.id, Evaluation.label, Evaluation.uploaded_at)
    return [
        (int(i), str(lb), t)
        for i, lb, t in conn.execute(q.order_by(Evaluation.id.desc()).limit(limit))
    ]


def evaluation(*, conn: Connection, evaluation_id: int) -> EvaluationRow:
    """One uploaded result (404 if none)."""
    row = conn.execute(
        select(Evaluation.id, Evaluation.label, Evaluation.uploaded_at, Evaluation.doc).where(
            Evaluation.id == evaluation_id
        )
    ).first()
    if row is None:
        raise NotFoundError(f"no evaluation {evaluation_id}")
    doc = json.loads(row.doc)
    return EvaluationRow(
        int(row.id), str(row.label), row.uploaded_at, doc["trials"], doc["rooms"], doc["strategies"]
    )
