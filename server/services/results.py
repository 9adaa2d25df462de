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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import Connection, func, insert, select

from formats import is_label, json_problem, parse_json
from server.db import BankRun, Decision, Evaluation, Room, Trial
from server.errors import InvalidError, NotFoundError


def oracle_tag(*, conn: Connection) -> str:
    """What the rooms' cov_o depend on (the bank and the rooms), as a cache key."""
    bank = conn.execute(select(func.count()).select_from(BankRun)).scalar_one()
    rooms, last = conn.execute(select(func.count(), func.max(Room.id))).one()
    return f"{bank}-{rooms}-{last or 0}"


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


def oracles(*, conn: Connection) -> dict[int, float]:
    """cov_o by room id: test rooms with a bank, and fleet rooms on such a test room's map."""
    means = (
        select(BankRun.room_id, BankRun.machine_id, func.avg(BankRun.coverage))
        .group_by(BankRun.room_id, BankRun.machine_id)
    )  # fmt: skip
    best: dict[int, float] = {}
    for room_id, _, mean in conn.execute(means):
        r = int(room_id)
        best[r] = max(best.get(r, -math.inf), float(mean))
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


def fleet_regret(
    *, conn: Connection, oracle: dict[int, float], horizon: int | None = None
) -> FleetRegret:
    """Regret per strategy from the trials of the rooms in ``oracle`` (see the module)."""
    if not oracle:
        return FleetRegret(horizon=0)
    q = (
        select(Trial.room_id, Decision.strategy, Trial.coverage)
        .join(Decision, Decision.id == Trial.decision_id)
        .where(Trial.room_id.in_(list(oracle)))
        .order_by(Trial.room_id, Decision.trial)
    )
    rooms: dict[int, tuple[set[str], list[float]]] = {}
    for room_id, strategy, coverage in conn.execute(q):
        names, covs = rooms.setdefault(int(room_id), (set(), []))
        names.add(str(strategy))
        covs.append(float(coverage))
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
