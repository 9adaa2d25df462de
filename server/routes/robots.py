"""The robots' API: ``POST /recommend``, ``POST /report``, ``GET /machines/{machine_id}``.

These handlers are coroutines that call the database synchronously, on the event loop. Each
request costs one to three short statements (a fraction of a millisecond each); a trip through
the thread pool, which a plain ``def`` handler takes, costs more than that and, under load, makes
latencies unfair. Several server processes give the parallelism (``fleetrec serve --workers``).
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Response
from fastapi.responses import JSONResponse
from sqlalchemy import bindparam, select

from server.db.models import Machine
from server.deps import Caller, State
from server.errors import NotFoundError
from server.schemas import (
    MAX_ID,
    ErrorBody,
    RecommendRequest,
    RecommendResponse,
    ReportCreate,
    TrialRead,
)
from server.services.decisions import recommend
from server.services.reports import record_report

router = APIRouter(tags=["robots"])
_MACHINE_DOC = select(Machine.doc, Machine.sha256).where(Machine.id == bindparam("machine_id"))
ERRORS: dict[int | str, dict[str, Any]] = {
    s: {"model": ErrorBody} for s in (401, 403, 404, 409, 422)
}


@router.post("/recommend", response_model=RecommendResponse, responses=ERRORS)
async def post_recommend(body: RecommendRequest, state: State, caller: Caller) -> RecommendResponse:
    """The next machine for a room, chosen by its strategy; the decision is stored first."""
    out = recommend(
        engine=state.engine, library=state.library.get(), settings=state.settings,
        room_name=body.room_id, principal=caller,
    )  # fmt: skip
    state.metrics.decisions.inc()
    return out


@router.post(
    "/report",
    response_model=TrialRead,
    status_code=201,
    responses={200: {"model": TrialRead}, **ERRORS},
)
async def post_report(body: ReportCreate, state: State, caller: Caller) -> JSONResponse:
    """Store a run's coverage: 201 new, 200 the same report again, 409 a different one."""
    with state.engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        trial, new = record_report(conn=conn, report=body, principal=caller, names=state.names)
    state.metrics.reports.labels("stored" if new else "repeat").inc()
    return JSONResponse(trial.model_dump(), status_code=201 if new else 200)


@router.get("/machines/{machine_id}", responses={304: {"description": "not modified"}, **ERRORS})
async def get_machine(
    machine_id: Annotated[int, Path(ge=1, le=MAX_ID)], state: State, caller: Caller,
    if_none_match: Annotated[str | None, Header()] = None,
) -> Response:  # fmt: skip
    """A machine's JSON document (SPEC format), with its ETag."""
    with state.engine.connect() as conn:
        row = conn.execute(_MACHINE_DOC, {"machine_id": machine_id}).first()
    if row is None:
        raise NotFoundError(f"no machine {machine_id}")
    etag = f'"{row.sha256}"'
    headers = {"ETag": etag, "Cache-Control": "private, max-age=3600"}
    if if_none_match is not None and etag in [t.strip() for t in if_none_match.split(",")]:
        return Response(status_code=304, headers=headers)
    return Response(json.dumps(json.loads(row.doc)), media_type="application/json", headers=headers)
