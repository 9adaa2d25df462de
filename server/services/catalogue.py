"""The library as operators see it: machine cards, the rating matrix, rooms' maps."""

from __future__ import annotations

import datetime as dt
import hashlib
import json
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, func, select

from server.db import Decision, Machine, Rating, Room, RoomPicture, Trial
from server.errors import InvalidError, NotFoundError
from server.library import Library
from server.services.listings import split_counts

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
    has_diagram: bool = False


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
    offset: int = 0,
    only: int | None = None,
) -> list[MachineCard]:
    """Cards of the library's machines (or the others), in id order from ``offset``, with
    ``times_chosen``."""
    page = (
        select(Machine.id)
        .where(Machine.in_library.is_(in_library))
        .order_by(Machine.id)
        .limit(limit)
        .offset(offset)
    )  # on the index by kind: a far page skips ids, not rows
    if only is not None:
        page = page.where(Machine.id == only)
    q = (
        select(
            Machine.id,
            Machine.name,
            Machine.in_library,
            Room.name.label("room"),
            Machine.library_coverage,
            Machine.picture.is_not(None).label("pic"),
            Machine.sha256,
            Machine.diagram.is_not(None).label("dia"),
        )
        .outerjoin(Room, Room.id == Machine.source_room_id)
        .where(Machine.id.in_(page.scalar_subquery()))
        .order_by(Machine.id)
    )
    rows = conn.execute(q).all()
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
            bool(r.dia),
        )
        for r in rows
    ]


def count_machines(*, conn: Connection) -> dict[bool, int]:
    """How many machines are in the library (``True``) and how many are not (``False``)."""
    q = select(Machine.in_library, func.count()).group_by(Machine.in_library)
    found = {bool(k): int(n) for k, n in conn.execute(q)}
    return {True: found.get(True, 0), False: found.get(False, 0)}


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


def machine_image(
    *, conn: Connection, machine_id: int, kind: Literal["picture", "diagram"]
) -> tuple[str, bytes | None]:
    """A machine's sha256 and its stored ``picture`` (a run) or ``diagram`` (its states), None
    if none is stored; 404 if no machine."""
    column = Machine.picture if kind == "picture" else Machine.diagram
    row = conn.execute(select(Machine.sha256, column).where(Machine.id == machine_id)).first()
    if row is None:
        raise NotFoundError(f"no machine {machine_id}")
    return str(row[0]), row[1]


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
    splits = split_counts(conn=conn)
    ratings = conn.execute(select(func.count()).select_from(Rating)).scalar_one()
    return {"ratings": int(ratings), "train_rooms": splits["train"], "fleet_rooms": splits["fleet"]}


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
class RoomMap:
    """What the console holds of a room's map: whether it knows one, and its stored picture."""

    has_map: bool
    """A grid stored (training and test rooms) or a map reference its robot sent (fleet)."""
    machine_id: int | None = None
    basis: str | None = None
    """How that machine was found best: ``ratings``, ``bank`` or ``trials``."""
    mean: float | None = None
    coverage: float | None = None
    sha256: str | None = None
    drawn_at: dt.datetime | None = None


def room_map(*, conn: Connection, room_id: int) -> RoomMap:
    """A room's map: known or not, and what its stored picture shows (not the picture itself)."""
    p = RoomPicture
    row = conn.execute(
        select(Room.split, Room.grid.is_not(None).label("grid"), Room.meta, p.machine_id,
               p.basis, p.mean, p.coverage, p.sha256, p.drawn_at)
        .outerjoin(p, p.room_id == Room.id)
        .where(Room.id == room_id)
    ).first()  # fmt: skip
    if row is None:
        raise NotFoundError(f"no room {room_id}")
    has_map = bool(row.grid) or (row.split == "fleet" and _sent_map(row.meta))
    if row.machine_id is None:
        return RoomMap(has_map)
    return RoomMap(True, int(row.machine_id), str(row.basis), row.mean, float(row.coverage),
                   str(row.sha256), row.drawn_at)  # fmt: skip


def _sent_map(meta: str | None) -> bool:
    """Whether a fleet room's robot sent a map reference (``meta.ref``)."""
    try:
        ref = json.loads(meta or "{}").get("ref")
    except (ValueError, AttributeError):
        return False
    return isinstance(ref, str) and bool(ref)


def room_map_png(*, conn: Connection, room_id: int) -> bytes:
    """A room's stored picture (404 if none)."""
    png = conn.execute(select(RoomPicture.png).where(RoomPicture.room_id == room_id)).scalar()
    if png is None:
        raise NotFoundError(f"room {room_id} has no stored picture of its map")
    return bytes(png)
