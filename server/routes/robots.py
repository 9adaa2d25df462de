"""The robots' API: ``POST /recommend``, ``POST /report``, ``GET /machines/{machine_id}``.

These handlers are coroutines that hand their database work to a worker thread
(``AppState.write``, ``AppState.read``): a statement that waits (for SQLite's write lock, for a
slow database) then holds up that request only, never the event loop, so ``/health`` and reads
go on answering. A write that cannot have the database within ``FLEETREC_LOCK_TIMEOUT_S`` is
answered 503 with ``Retry-After``, which robots retry.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Response
from fastapi.responses import JSONResponse
from sqlalchemy import Engine, bindparam, select

from formats import MAX_ID, ErrorBody, RecommendRequest, RecommendResponse, ReportCreate, TrialRead
from server.bodies import JSONRoute
from server.db.models import Machine
from server.deps import Caller, StateDep
from server.errors import ForbiddenError, NotFoundError
from server.services.decisions import recommend
from server.services.reports import record_report
from server.services.rooms import RoomNames
from server.services.tokens import NOT_YOURS, Principal

router = APIRouter(tags=["robots"], route_class=JSONRoute)
_MACHINE_DOC = select(Machine.doc, Machine.sha256).where(Machine.id == bindparam("machine_id"))
ERRORS: dict[int | str, dict[str, Any]] = {
    s: {"model": ErrorBody} for s in (401, 403, 404, 409, 422)
}


@router.post("/recommend", response_model=RecommendResponse, responses=ERRORS)
async def post_recommend(
    body: RecommendRequest, state: StateDep, caller: Caller
) -> RecommendResponse:
    """The next machine for a room, chosen by its strategy; the decision is stored first.

    A robot gets the same 403 for a room that is not its own and for one that does not exist.
    """
    try:
        out = await state.write(
            recommend, engine=state.engine, library=state.library.get(),
            settings=state.settings, room_name=body.room_id, principal=caller,
        )  # fmt: skip
    except NotFoundError:
        if not caller.is_operator:
            raise ForbiddenError(NOT_YOURS) from None
        raise
    state.metrics.decisions.inc()
    return out


def _record(
    engine: Engine, report: ReportCreate, principal: Principal, names: RoomNames
) -> tuple[TrialRead, bool]:
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        return record_report(conn=conn, report=report, principal=principal, names=names)


@router.post(
    "/report",
    response_model=TrialRead,
    status_code=201,
    responses={200: {"model": TrialRead}, **ERRORS},
)
async def post_report(body: ReportCreate, state: StateDep, caller: Caller) -> JSONResponse:
    """Store a run's coverage: 201 new, 200 the same report again, 409 a different one."""
    trial, new = await state.write(
        _record, engine=state.engine, report=body, principal=caller, names=state.names
    )
    state.metrics.reports.labels("stored" if new else "repeat").inc()
    return JSONResponse(trial.model_dump(), status_code=201 if new else 200)


@router.get("/machines/{machine_id}", responses={304: {"description": "not modified"}, **ERRORS})
async def get_machine(
    machine_id: Annotated[int, Path(ge=1, le=MAX_ID)], state: StateDep, caller: Caller,
    if_none_match: Annotated[str | None, Header()] = None,
) -> Response:  # fmt: skip
    """A machine's JSON document (SPEC format), with its ETag."""
    row = await state.read(_machine_row, engine=state.reader, machine_id=machine_id)
    if row is None:
        raise NotFoundError(f"no machine {machine_id}")
    etag = f'"{row.sha256}"'
    headers = {"ETag": etag, "Cache-Control": "private, max-age=3600"}
    if if_none_match is not None and etag in [t.strip() for t in if_none_match.split(",")]:
        return Response(status_code=304, headers=headers)
    doc = json.dumps(json.loads(row.doc), allow_nan=False)  # standard JSON, or a 500
    return Response(doc, media_type="application/json", headers=headers)


def _machine_row(engine: Engine, machine_id: int) -> Any:
    with engine.connect() as conn:
        return conn.execute(_MACHINE_DOC, {"machine_id": machine_id}).first()
