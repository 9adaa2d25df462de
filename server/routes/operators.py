"""The operators' API: rooms, machines, ratings, predictions, statistics, tokens."""

from __future__ import annotations

import csv
import io
import json
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Header, Query, Response
from sqlalchemy import func, select

from server.bodies import JSONRoute
from server.db.engine import write_transaction
from server.db.models import Decision, Machine, Rating, Room, Trial
from server.deps import Caller, State
from server.errors import InvalidError
from server.schemas import (
    MAX_ID,
    ErrorBody,
    MachineCreate,
    MachineRead,
    MachineStats,
    Prediction,
    RoomCreate,
    RoomId,
    RoomRead,
    Split,
    StrategyUpdate,
    TokenCreate,
    TokenRead,
    TrialRead,
    params_of,
)
from server.services.decisions import room_history, room_strategy
from server.services.machines import create_machine
from server.services.rooms import (
    create_room,
    get_room,
    history,
    measured,
    set_strategy,
    visible_room,
)
from server.services.tokens import create_token

router = APIRouter(tags=["operators"], route_class=JSONRoute)
Offset = Annotated[int, Query(ge=0, le=MAX_ID)]
ERRORS: dict[int | str, dict[str, Any]] = {
    s: {"model": ErrorBody} for s in (401, 403, 404, 409, 422)
}


def _room_read(state: State, name: str, with_history: bool = True) -> RoomRead:
    library = state.library.get()
    with state.reader.connect() as conn:
        room = get_room(conn=conn, name=name)
        trials = history(conn=conn, room_id=room.id)
        stats = measured(conn=conn, room_id=room.id)
        h = room_history(conn=conn, room_id=room.id, library=library)
    strategy, _ = room_strategy(room, state.settings)
    best = max(stats, key=lambda s: (s[2], -s[0]), default=None)
    out = RoomRead(
        room_id=room.name, split=room.split, origin=room.origin, strategy=strategy,
        trials=len(trials),
        machines=[MachineStats(machine_id=m, count=n, mean=v) for m, n, v in stats],
    )  # fmt: skip
    if library.machine_ids:
        pred = library.predictor.predict(h.means, exclude=h.own_row)
        j = int(np.argmax(pred.mean))
        out.best_machine_id = library.machine_ids[j]
        out.best_estimate = float(pred.mean[j])
        if best is not None and pred.mean[j] > 0:
            out.predicted_regret = float(max(0.0, (pred.mean[j] - best[2]) / pred.mean[j]))
    if with_history:
        out.history = [
            TrialRead(
                trial_id=t, room_id=room.name, machine_id=m, coverage=c, decision_id=d, report_id=r
            )
            for t, m, c, d, r in trials
        ]
    return out


@router.get("/rooms", response_model=list[RoomRead], responses=ERRORS)
def list_rooms(
    state: State, caller: Caller, split: Split | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Offset = 0,
) -> list[RoomRead]:  # fmt: skip
    """Rooms (optionally of one split), without their histories."""
    caller.require_operator()
    q = select(Room.name).order_by(Room.id).limit(limit).offset(offset)
    if split is not None:
        q = q.where(Room.split == split)
    with state.reader.connect() as conn:
        names = [str(n) for n in conn.execute(q).scalars()]
    return [_room_read(state, n, with_history=False) for n in names]


@router.post("/rooms", response_model=RoomRead, status_code=201, responses=ERRORS)
def post_room(body: RoomCreate, state: State, caller: Caller) -> RoomRead:
    """Register a fleet room, optionally with its strategy and ``meta.strategy_params``."""
    caller.require_operator()
    meta = {}
    if body.strategy is not None:
        meta = {"strategy_params": params_of(body.meta.strategy_params)}
    with write_transaction(state.engine) as conn:
        create_room(conn=conn, name=body.room_id, strategy=body.strategy, meta=meta)
    return _room_read(state, body.room_id)


@router.get("/rooms/{room_id}", response_model=RoomRead, responses=ERRORS)
def get_room_read(room_id: RoomId, state: State, caller: Caller) -> RoomRead:
    """A room's history, each machine's measured mean and count, its best estimate."""
    with state.reader.connect() as conn:
        visible_room(conn=conn, name=room_id, principal=caller)
    return _room_read(state, room_id)


@router.put("/rooms/{room_id}/strategy", response_model=RoomRead, responses=ERRORS)
def put_strategy(room_id: RoomId, body: StrategyUpdate, state: State, caller: Caller) -> RoomRead:
    """Set the room's strategy (and its parameters)."""
    caller.require_operator()
    with write_transaction(state.engine) as conn:
        set_strategy(
            conn=conn,
            room=get_room(conn=conn, name=room_id),
            strategy=body.strategy,
            params=params_of(body.params),
            config=state.settings.recommender,
        )
    return _room_read(state, room_id)


@router.get("/rooms/{room_id}/predictions", response_model=list[Prediction], responses=ERRORS)
def get_predictions(room_id: RoomId, state: State, caller: Caller) -> list[Prediction]:
    """The kNN mean and deviation of every library machine, given the room's measurements."""
    library = state.library.get()
    with state.reader.connect() as conn:
        room = visible_room(conn=conn, name=room_id, principal=caller)
        h = room_history(conn=conn, room_id=room.id, library=library)
    if not library.machine_ids:
        return []
    p = library.predictor.predict(h.means, exclude=h.own_row)
    return [Prediction(machine_id=m, mean=float(p.mean[j]), sd=float(np.sqrt(p.var[j])))
            for j, m in enumerate(library.machine_ids)]  # fmt: skip


@router.get("/machines", response_model=list[MachineRead], responses=ERRORS)
def list_machines(
    state: State, caller: Caller, library: bool | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Offset = 0,
) -> list[MachineRead]:  # fmt: skip
    """Machines, the library's or all."""
    q = select(Machine.id, Machine.name, Machine.in_library, Machine.sha256).order_by(Machine.id)
    if library is not None:
        q = q.where(Machine.in_library.is_(library))
    with state.reader.connect() as conn:
        rows = conn.execute(q.limit(limit).offset(offset)).all()
    return [
        MachineRead(machine_id=int(i), name=n, in_library=bool(b), sha256=h) for i, n, b, h in rows
    ]


@router.post("/machines", response_model=MachineRead, status_code=201, responses=ERRORS)
def upload_machine(body: MachineCreate, state: State, caller: Caller) -> MachineRead:
    """Store a new state machine after validating it (422 names the bad field; 409: name taken)."""
    caller.require_operator()
    with write_transaction(state.engine) as conn:
        return create_machine(conn=conn, name=body.name, doc=body.machine)


@router.get("/ratings", responses={200: {"content": {"text/csv": {}}}, **ERRORS})
def list_ratings(
    state: State, caller: Caller, room_id: RoomId | None = None,
    machine_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
    limit: Annotated[int, Query(ge=1, le=100_000)] = 1000,
    offset: Offset = 0,
    accept: Annotated[str | None, Header()] = None,
) -> Response:  # fmt: skip
    """Cells of R (room, machine, coverage, runs, source); CSV with ``Accept: text/csv``."""
    caller.require_operator()
    q = (
        select(Room.name, Rating.machine_id, Rating.coverage, Rating.runs, Rating.source)
        .join(Room, Room.id == Rating.room_id)
        .order_by(Rating.room_id, Rating.machine_id)
    )
    if room_id is not None:
        q = q.where(Room.name == room_id)
    if machine_id is not None:
        q = q.where(Rating.machine_id == machine_id)
    with state.reader.connect() as conn:
        rows = conn.execute(q.limit(limit).offset(offset)).all()
    keys = ("room_id", "machine_id", "coverage", "runs", "source")
    if accept is not None and "text/csv" in accept:
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(keys)
        w.writerows(rows)
        return Response(buf.getvalue(), media_type="text/csv")

    return Response(
        json.dumps([dict(zip(keys, r, strict=True)) for r in rows], allow_nan=False),
        media_type="application/json",
    )


@router.get("/stats", responses=ERRORS)
def get_stats(state: State, caller: Caller) -> dict[str, Any]:
    """Fleet statistics."""
    caller.require_operator()
    library = state.library.get()
    with state.reader.connect() as conn:
        splits = dict(conn.execute(select(Room.split, func.count()).group_by(Room.split)).all())

        def count(table: Any) -> int:
            return int(conn.execute(select(func.count()).select_from(table)).scalar_one())

        return {
            "rooms": {s: int(splits.get(s, 0)) for s in ("train", "test", "fleet")},
            "machines": count(Machine), "library": len(library.machine_ids),
            "ratings": count(Rating), "decisions": count(Decision), "trials": count(Trial),
            "fleet_rooms_in_R": library.fleet_rows,
            "recommender": state.settings.recommender.model_dump(mode="json"),
        }  # fmt: skip


@router.post("/tokens", response_model=TokenRead, status_code=201, responses=ERRORS)
def post_token(body: TokenCreate, state: State, caller: Caller) -> TokenRead:
    """Create a token (a robot token for unknown rooms registers them)."""
    caller.require_operator()
    if body.role == "robot" and not body.room_ids:
        raise InvalidError("a robot token needs room_ids")
    with write_transaction(state.engine) as conn:
        token = create_token(conn=conn, role=body.role, room_names=body.room_ids, label=body.label)
    return TokenRead(token=token, role=body.role, room_ids=body.room_ids)
