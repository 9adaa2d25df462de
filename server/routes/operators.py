"""The operators' API: rooms, machines, ratings, predictions, statistics, tokens."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Depends, Header, Path, Query, Response

from formats import (
    MAX_ID,
    ErrorBody,
    MachineRead,
    MachineStats,
    RoomId,
    RoomRead,
    Split,
    TokenCreate,
    TokenRead,
    TrialRead,
)
from server.bodies import JSONRoute
from server.db import write_transaction
from server.deps import Caller, StateDep
from server.errors import InvalidError, NotFoundError
from server.schemas import (
    MachineCreate,
    Prediction,
    RoomCreate,
    StrategyUpdate,
    TokenInfoRead,
    params_of,
)
from server.services import (
    RATING_COLUMNS,
    RoomQuery,
    RoomSummary,
    TokenInfo,
    create_machine,
    create_room,
    create_token_row,
    get_room,
    list_tokens,
    machine_rows,
    rating_rows,
    record,
    revoke_token,
    room_history,
    room_map_features,
    room_summaries,
    room_summary,
    room_trials,
    set_strategy,
    table_counts,
    visible_room,
)

router = APIRouter(tags=["operators"], route_class=JSONRoute)
Offset = Annotated[int, Query(ge=0, le=MAX_ID)]
Limit = Annotated[int, Query(ge=1, le=1000)]
"""A listing's page: at most 1,000 rows (each listing has its own default)."""
ERRORS: dict[int | str, dict[str, Any]] = {
    s: {"model": ErrorBody} for s in (401, 403, 404, 409, 422)
}


@dataclass(frozen=True)
class Page:
    """The page of a listing the caller asked for: ``limit`` rows from ``offset``."""

    limit: int
    offset: int


def page_of(default_limit: int) -> Any:
    """The dependency that reads a listing's ``limit`` (``default_limit`` unless given) and
    ``offset`` query parameters."""

    def page(limit: Limit = default_limit, offset: Offset = 0) -> Page:
        return Page(limit, offset)

    return Depends(page)


def room_read(summary: RoomSummary, trials: list[TrialRead] | None = None) -> RoomRead:
    """The API's view of a room's summary."""
    return RoomRead(
        room_id=summary.room.name, split=summary.room.split, origin=summary.room.origin,
        strategy=summary.strategy, trials=summary.trials,
        machines=[MachineStats(machine_id=m.machine_id, count=m.count, mean=m.mean)
                  for m in summary.machines],
        best_machine_id=summary.predicted_machine_id, best_estimate=summary.predicted_mean,
        predicted_regret=summary.predicted_regret, history=trials or [],
    )  # fmt: skip


def _room_read(state: StateDep, name: str, with_history: bool = True) -> RoomRead:
    library = state.library.get()
    with state.reader.connect() as conn:
        summary = room_summary(conn=conn, library=library, settings=state.settings, name=name)
        if summary is None:
            raise NotFoundError(f"no room {name!r}")
        trials = room_trials(conn=conn, room_id=summary.room.id) if with_history else []
    return room_read(summary, [
        TrialRead(trial_id=t, room_id=name, machine_id=m, coverage=c, decision_id=d, report_id=r)
        for t, m, c, d, r in trials
    ])  # fmt: skip


@router.get("/rooms", response_model=list[RoomRead], responses=ERRORS)
def list_rooms(
    state: StateDep, caller: Caller, page: Annotated[Page, page_of(100)], split: Split | None = None
) -> list[RoomRead]:
    """Rooms (optionally of one split), without their histories."""
    caller.require_operator()
    query = RoomQuery(split=split, limit=page.limit, offset=page.offset)
    library = state.library.get()
    with state.reader.connect() as conn:
        rows = room_summaries(conn=conn, library=library, settings=state.settings, query=query)
    return [room_read(r) for r in rows]


@router.post(
    "/rooms", response_model=RoomRead, status_code=201, responses={**ERRORS, 413: ERRORS[422]}
)
def post_room(body: RoomCreate, state: StateDep, caller: Caller) -> RoomRead:
    """Register a fleet room, optionally with its strategy and ``meta.strategy_params``, and with
    its map (an occupancy image, base64): its features are computed and stored with the room; a
    map that is not an image, is empty, has no floor a robot fits in (422) or is too big (413)
    registers nothing."""
    caller.require_operator()
    meta: dict[str, Any] = body.meta.model_dump(exclude_none=True, include={"ref", "resolution_m"})
    if body.strategy is not None:
        meta["strategy_params"] = params_of(body.meta.strategy_params)
    features = None
    if body.map is not None:
        s = state.settings
        features = room_map_features(
            body.map, max_bytes=s.max_map_bytes, max_pixels=s.max_map_pixels
        )
    with write_transaction(state.engine) as conn:
        create_room(
            conn=conn, name=body.room_id, strategy=body.strategy, meta=meta, features=features
        )
    return _room_read(state, body.room_id)


@router.get("/rooms/{room_id}", response_model=RoomRead, responses=ERRORS)
def get_room_read(room_id: RoomId, state: StateDep, caller: Caller) -> RoomRead:
    """A room's history, each machine's measured mean and count, its best estimate."""
    with state.reader.connect() as conn:
        visible_room(conn=conn, name=room_id, principal=caller)
    return _room_read(state, room_id)


@router.put("/rooms/{room_id}/strategy", response_model=RoomRead, responses=ERRORS)
def put_strategy(
    room_id: RoomId, body: StrategyUpdate, state: StateDep, caller: Caller
) -> RoomRead:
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
        record(conn=conn, principal=caller, action="strategy", target=room_id,
               detail={"strategy": body.strategy, "params": params_of(body.params)})  # fmt: skip
    return _room_read(state, room_id)


@router.get("/rooms/{room_id}/predictions", response_model=list[Prediction], responses=ERRORS)
def get_predictions(room_id: RoomId, state: StateDep, caller: Caller) -> list[Prediction]:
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
    state: StateDep,
    caller: Caller,
    page: Annotated[Page, page_of(200)],
    library: bool | None = None,
) -> list[MachineRead]:
    """Machines, the library's or all."""
    with state.reader.connect() as conn:
        rows = machine_rows(conn=conn, library=library, limit=page.limit, offset=page.offset)
    return [
        MachineRead(machine_id=int(i), name=n, in_library=bool(b), sha256=h) for i, n, b, h in rows
    ]


@router.post("/machines", response_model=MachineRead, status_code=201, responses=ERRORS)
def upload_machine(body: MachineCreate, state: StateDep, caller: Caller) -> MachineRead:
    """Store a new state machine after validating it (422 names the bad field; 409: name taken)."""
    caller.require_operator()
    with write_transaction(state.engine) as conn:
        out = create_machine(conn=conn, name=body.name, doc=body.machine)
        record(conn=conn, principal=caller, action="machine", target=f"machine {out.machine_id}",
               detail={"name": body.name})  # fmt: skip
    return out


@router.get("/ratings", responses={200: {"content": {"text/csv": {}}}, **ERRORS})
def list_ratings(
    state: StateDep, caller: Caller, room_id: RoomId | None = None,
    machine_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
    limit: Annotated[int, Query(ge=1, le=100_000)] = 1000,
    offset: Offset = 0,
    accept: Annotated[str | None, Header()] = None,
) -> Response:  # fmt: skip
    """Cells of R (room, machine, coverage, runs, source); CSV with ``Accept: text/csv``."""
    caller.require_operator()
    with state.reader.connect() as conn:
        rows = rating_rows(conn=conn, room=room_id, machine_id=machine_id, limit=limit,
                           offset=offset)  # fmt: skip
    keys = RATING_COLUMNS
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
def get_stats(state: StateDep, caller: Caller) -> dict[str, Any]:
    """Fleet statistics."""
    caller.require_operator()
    library = state.library.get()
    with state.reader.connect() as conn:
        counts = table_counts(conn=conn)
    return counts | {
        "library": len(library.machine_ids), "fleet_rooms_in_R": library.fleet_rows,
        "recommender": state.settings.recommender.model_dump(mode="json"),
    }  # fmt: skip


@router.post("/tokens", response_model=TokenRead, status_code=201, responses=ERRORS)
def post_token(body: TokenCreate, state: StateDep, caller: Caller) -> TokenRead:
    """Create a token (a robot token for unknown rooms registers them)."""
    caller.require_operator()
    if body.role == "robot" and not body.room_ids:
        raise InvalidError("a robot token needs room_ids")
    with write_transaction(state.engine) as conn:
        token_id, token = create_token_row(
            conn=conn, role=body.role, room_names=body.room_ids, label=body.label
        )
        record(conn=conn, principal=caller, action="token.create", target=f"token {token_id}",
               detail={"role": body.role, "label": body.label})  # fmt: skip
    return TokenRead(token=token, role=body.role, room_ids=body.room_ids, token_id=token_id)


def _token_info(t: TokenInfo) -> TokenInfoRead:
    return TokenInfoRead(token_id=t.id, label=t.label, role=t.role, room_ids=t.room_ids,
                         created_at=t.created_at, revoked_at=t.revoked_at)  # fmt: skip


@router.get("/tokens", response_model=list[TokenInfoRead], responses=ERRORS)
def get_tokens(
    state: StateDep, caller: Caller, page: Annotated[Page, page_of(1000)]
) -> list[TokenInfoRead]:
    """Tokens, newest first (label, role, rooms, created, revoked; never the token itself)."""
    caller.require_operator()
    with state.reader.connect() as conn:
        tokens = list_tokens(conn=conn, limit=page.limit, offset=page.offset)
    return [_token_info(t) for t in tokens]


@router.delete("/tokens/{token_id}", response_model=TokenInfoRead, responses=ERRORS)
def delete_token(
    token_id: Annotated[int, Path(ge=1, le=MAX_ID)], state: StateDep, caller: Caller
) -> TokenInfoRead:
    """Revoke a token (its console sessions end with it); revoking twice changes nothing."""
    caller.require_operator()
    with write_transaction(state.engine) as conn:
        info = revoke_token(conn=conn, token_id=token_id)
        record(conn=conn, principal=caller, action="token.revoke", target=f"token {token_id}",
               detail={"label": info.label})  # fmt: skip
    state.tokens.clear()
    return _token_info(info)
