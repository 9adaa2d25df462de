"""The library as operators see it: machine cards, the rating matrix, uploaded evaluations."""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, func, insert, select

from server.db.models import Decision, Evaluation, Machine, Rating, Room, Trial
from server.errors import InvalidError, NotFoundError
from server.library import Library

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class MachineCard:
    """What a machine's card shows."""

    id: int
    name: str
    in_library: bool
    source_room: str | None
    library_coverage: float | None
    mean_over_r: float | None
    chosen: int
    has_picture: bool
    sha256: str


def times_chosen(*, conn: Connection) -> dict[int, int]:
    """Decisions per machine (a scan of the decisions: callers keep it a few seconds)."""
    q = select(Decision.machine_id, func.count()).group_by(Decision.machine_id)
    return {int(m): int(n) for m, n in conn.execute(q)}


def machine_cards(
    *,
    conn: Connection,
    library: Library,
    chosen: dict[int, int],
    in_library: bool = True,
    limit: int = 500,
    only: int | None = None,
) -> list[MachineCard]:
    """Cards of the library's machines (or the uploaded ones), with ``times_chosen``."""
    q = (
        select(
            Machine.id,
            Machine.name,
            Machine.in_library,
            Room.name.label("room"),
            Machine.library_coverage,
            Machine.picture.is_not(None).label("pic"),
            Machine.sha256,
        )
        .outerjoin(Room, Room.id == Machine.source_room_id)
        .where(Machine.in_library.is_(in_library))
        .order_by(Machine.id)
        .limit(limit)
    )
    rows = conn.execute(q if only is None else q.where(Machine.id == only)).all()
    means = _column_means(library)
    return [
        MachineCard(
            int(r.id),
            str(r.name),
            bool(r.in_library),
            r.room,
            r.library_coverage,
            means.get(int(r.id)),
            chosen.get(int(r.id), 0),
            bool(r.pic),
            str(r.sha256),
        )
        for r in rows
    ]


def _column_means(library: Library) -> dict[int, float]:
    if not library.machine_ids or library.R.size == 0:
        return {}
    with np.errstate(all="ignore"):
        seen: npt.NDArray[np.bool_] = np.asarray(np.isfinite(library.R).any(axis=0))
        means = np.where(seen, np.nanmean(np.where(seen, library.R, 0.0), axis=0), np.nan)
    return {m: float(means[j]) for j, m in enumerate(library.machine_ids) if seen[j]}


@dataclass(frozen=True)
class MachineDoc:
    """A machine's card and its document."""

    card: MachineCard
    doc: dict[str, Any]


def machine_doc(
    *, conn: Connection, library: Library, machine_id: int, chosen: dict[int, int]
) -> MachineDoc:
    """One machine with its document (404 if there is none)."""
    row = conn.execute(
        select(Machine.in_library, Machine.doc).where(Machine.id == machine_id)
    ).first()
    if row is None:
        raise NotFoundError(f"no machine {machine_id}")
    cards = machine_cards(
        conn=conn, library=library, chosen=chosen, in_library=bool(row.in_library), only=machine_id
    )
    card = cards[0]
    return MachineDoc(card, json.loads(row.doc))


def machine_picture(*, conn: Connection, machine_id: int) -> tuple[str, bytes | None]:
    """A machine's sha256 and its stored picture (None if none was drawn); 404 if no machine."""
    row = conn.execute(
        select(Machine.sha256, Machine.picture).where(Machine.id == machine_id)
    ).first()
    if row is None:
        raise NotFoundError(f"no machine {machine_id}")
    return str(row.sha256), row.picture


def check_picture(data: bytes) -> bytes:
    """A picture to store with a machine: a PNG of at most 2 MB (422 otherwise)."""
    if not data.startswith(PNG_MAGIC):
        raise InvalidError("picture: not a PNG image")
    if len(data) > 2_000_000:
        raise InvalidError("picture: larger than 2 MB")
    return data


@dataclass(frozen=True)
class Matrix:
    """R as the console draws it: build rows (training rooms), then fleet rows."""

    R: npt.NDArray[np.float64]
    room_ids: list[int]
    build_rows: int
    machine_ids: tuple[int, ...]


def matrix_tag(*, conn: Connection, library: Library) -> str:
    """What the matrix shows, as an ETag: the library, the ratings and the trials stored."""
    n_ratings = conn.execute(select(func.count()).select_from(Rating)).scalar_one()
    last_trial = conn.execute(select(func.max(Trial.id))).scalar_one()
    ids = ",".join(map(str, library.machine_ids)).encode()
    return f"matrix-{hashlib.sha1(ids).hexdigest()[:10]}-{n_ratings}-{last_trial or 0}"


def rating_matrix_size(*, conn: Connection) -> dict[str, int]:
    """Cells of R stored by the build, and the rooms of each split."""
    splits = dict(conn.execute(select(Room.split, func.count()).group_by(Room.split)).all())
    ratings = conn.execute(select(func.count()).select_from(Rating)).scalar_one()
    return {
        "ratings": int(ratings),
        "train_rooms": int(splits.get("train", 0)),
        "fleet_rooms": int(splits.get("fleet", 0)),
    }


def rating_matrix(*, conn: Connection, library: Library) -> Matrix:
    """Training rooms' ratings, then fleet rooms' measured means, over the library's machines."""
    cols = library.column
    train = [
        int(i)
        for i in conn.execute(
            select(Room.id).where(Room.split == "train").order_by(Room.id)
        ).scalars()
    ]
    fleet = [
        int(i)
        for i in conn.execute(
            select(Room.id)
            .where(Room.split == "fleet", select(Trial.id).where(Trial.room_id == Room.id).exists())
            .order_by(Room.id)
        ).scalars()
    ]
    row = {r: a for a, r in enumerate(train + fleet)}
    R = np.full((len(row), max(1, len(cols))), np.nan)
    q = (
        select(Rating.room_id, Rating.machine_id, Rating.coverage)
        .join(Room, Room.id == Rating.room_id)
        .where(Room.split == "train")
    )
    for room_id, m, c in conn.execute(q):
        if int(m) in cols:
            R[row[int(room_id)], cols[int(m)]] = c
    if fleet:
        means = (
            select(Trial.room_id, Trial.machine_id, func.avg(Trial.coverage))
            .join(Room, Room.id == Trial.room_id)
            .where(Room.split == "fleet")
            .group_by(Trial.room_id, Trial.machine_id)
        )
        for room_id, m, c in conn.execute(means):
            if int(m) in cols and int(room_id) in row:
                R[row[int(room_id)], cols[int(m)]] = c
    return Matrix(R, train + fleet, len(train), library.machine_ids)


def cell_ratings(*, conn: Connection, room_id: int, machine_id: int) -> dict[str, Any]:
    """A cell of R: the room, the build's rating and the fleet's trials of that machine there."""
    room = conn.execute(select(Room.name, Room.split).where(Room.id == room_id)).first()
    if room is None:
        raise NotFoundError(f"no room {room_id}")
    rating = conn.execute(
        select(Rating.coverage, Rating.runs, Rating.seed, Rating.source).where(
            Rating.room_id == room_id, Rating.machine_id == machine_id
        )
    ).first()
    trials = conn.execute(
        select(Trial.id, Trial.coverage, Trial.created_at)
        .where(Trial.room_id == room_id, Trial.machine_id == machine_id)
        .order_by(Trial.id)
    ).all()
    return {
        "room": room.name,
        "split": room.split,
        "machine_id": machine_id,
        "rating": rating,
        "trials": trials,
    }


@dataclass(frozen=True)
class EvaluationRow:
    """An uploaded result: its label, when, and per strategy its final regret and curve."""

    id: int
    label: str
    uploaded_at: dt.datetime
    trials: int
    rooms: int
    strategies: dict[str, dict[str, Any]]


def parse_evaluation(text: str) -> dict[str, Any]:
    """The parts of a ``fleetrec evaluate``/``demo`` result the page shows; 422 naming the field."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidError(
            f"not JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
        ) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("strategies"), dict):
        raise InvalidError("strategies: missing (a result of fleetrec evaluate or fleetrec demo)")
    out: dict[str, dict[str, Any]] = {}
    for name, s in doc["strategies"].items():
        if not isinstance(s, dict):
            raise InvalidError(f"strategies.{name}: not an object")
        try:
            final, se = float(s["final_regret"]), float(s.get("stderr", math.nan))
            curve = [float(v) for v in s["curve"]]
        except (KeyError, TypeError, ValueError):
            raise InvalidError(f"strategies.{name}: needs final_regret and curve") from None
        out[str(name)[:64]] = {"final_regret": final, "stderr": se, "curve": curve}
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
