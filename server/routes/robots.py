"""The robots' API: ``POST /recommend``, ``POST /report``, ``GET /machines/{machine_id}``.

These handlers never wait for the database on the event loop: ``/recommend`` and ``/report``
hand their job to the group commit (``server.groupcommit``), which runs the jobs that arrive
together in one transaction on the asyncio engine and answers each once it committed;
``/machines/{id}`` reads with the asyncio reader. A job that cannot have the database within
``FLEETREC_LOCK_TIMEOUT_S`` is answered 503 with ``Retry-After``, which robots retry.
"""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Request, Response
from sqlalchemy.exc import DBAPIError

from formats import MAX_ID, ErrorBody, RecommendRequest, RecommendResponse, ReportCreate, TrialRead
from server.bodies import JSONRoute
from server.deps import BEARER_SECURITY, robot_call
from server.errors import ForbiddenError, InvalidError, NotFoundError, UnauthorizedError
from server.groupcommit import unavailable
from server.services import (
    NOT_YOURS,
    REVOKED,
    Job,
    Reported,
    machine_document,
    revoked_among,
)

router = APIRouter(tags=["robots"], route_class=JSONRoute)
ERRORS: dict[int | str, dict[str, Any]] = {
    s: {"model": ErrorBody} for s in (401, 403, 404, 409, 422)
}
NO_LIBRARY = "the database has no library machines: build it first (fleetrec build)"


def _json(body: str, status: int = 200) -> Response:
    return Response(body, status_code=status, media_type="application/json")


@router.post(
    "/recommend", response_model=RecommendResponse, responses=ERRORS,
    openapi_extra=BEARER_SECURITY,
)  # fmt: skip
async def post_recommend(body: RecommendRequest, request: Request) -> Response:
    """The next machine for a room, chosen by its strategy; the decision is stored first.

    A robot gets the same 403 for a room that is not its own and for one that does not exist.
    """
    state, caller = await robot_call(request)
    if not (await state.library.current()).machine_ids:
        raise InvalidError(NO_LIBRARY)
    try:
        out: RecommendResponse = await state.hot.submit(Job(caller, room_name=body.room_id))
    except NotFoundError:
        if not caller.is_operator:
            raise ForbiddenError(NOT_YOURS) from None
        raise
    state.metrics.decisions.inc()
    return _json(out.model_dump_json())


@router.post(
    "/report",
    response_model=TrialRead,
    status_code=201,
    responses={200: {"model": TrialRead}, **ERRORS},
    openapi_extra=BEARER_SECURITY,
)
async def post_report(body: ReportCreate, request: Request) -> Response:
    """Store a run's coverage: 201 new, 200 the same report again, 409 a different one.

    With ``"next": true`` the answer's ``next`` is the room's next decision (what ``POST
    /recommend`` would answer), made in the same transaction: one round trip per trial. It is
    null where no decision could be made (the robot then asks ``POST /recommend``).
    """
    state, caller = await robot_call(request)
    if body.next and not (await state.library.current()).machine_ids:
        body = body.model_copy(update={"next": False})  # the report is stored all the same
    out: Reported = await state.hot.submit(Job(caller, report=body))
    state.metrics.reports.labels("stored" if out.new else "repeat").inc()
    if out.trial.next is not None:
        state.metrics.decisions.inc()
    return _json(out.trial.model_dump_json(), 201 if out.new else 200)


@router.get(
    "/machines/{machine_id}", responses={304: {"description": "not modified"}, **ERRORS},
    openapi_extra=BEARER_SECURITY,
)  # fmt: skip
async def get_machine(
    machine_id: Annotated[int, Path(ge=1, le=MAX_ID)], request: Request,
    if_none_match: Annotated[str | None, Header()] = None,
) -> Response:  # fmt: skip
    """A machine's JSON document (SPEC format), with its ETag.

    The caller's token comes from the hot path's cache; its revocation is read with the document
    (on the asyncio reader, as the rest: nothing of this route waits on a thread)."""
    state, caller = await robot_call(request)
    try:
        async with state.areader.connect() as conn:
            if caller.token_id is not None and await revoked_among(conn, {caller.token_id}):
                raise UnauthorizedError(REVOKED)
            row = await machine_document(conn=conn, machine_id=machine_id)
    except (OSError, DBAPIError) as exc:  # a database down or restarting: 503, robots retry
        raise unavailable(exc) from exc
    if row is None:
        raise NotFoundError(f"no machine {machine_id}")
    text, sha256 = row
    etag = f'"{sha256}"'
    headers = {"ETag": etag, "Cache-Control": "private, max-age=3600"}
    if if_none_match is not None and etag in [t.strip() for t in if_none_match.split(",")]:
        return Response(status_code=304, headers=headers)
    doc = json.dumps(json.loads(text), allow_nan=False)  # standard JSON, or a 500
    return Response(doc, media_type="application/json", headers=headers)
