"""The console's library pages: machines (cards, upload), the rating matrix, strategies."""

from __future__ import annotations

import json
import logging
import math
import re
from typing import Annotated, Any, Literal

import anyio
from fastapi import APIRouter, Path, Query, Request
from fastapi.responses import RedirectResponse, Response
from sqlalchemy import Connection
from sqlalchemy.exc import SQLAlchemyError
from starlette.datastructures import UploadFile

from formats import MAX_ID, is_room_id, json_problem, parse_json
from server.deps import AppState, StateDep
from server.errors import ConflictError, InvalidError, NotFoundError
from server.services import catalogue, create_machine, last_trial_id, results
from server.ui import charts, forms
from server.ui.auth import SIGNED_IN, CheckedForm, User
from server.ui.changes import change
from server.ui.charts import (
    chart_response,
    heatmap_cell,
    heatmap_chart,
    regret_chart,
    stored_png,
)
from server.ui.diagrams import draw_missing_diagrams, drawer
from server.ui.render import kept, keyed, page
from server.ui.slow import Lane

router = APIRouter(prefix="/ui", include_in_schema=False)
MachineId = Annotated[int, Path(ge=1, le=MAX_ID)]
log = logging.getLogger(__name__)
PAGE_SIZE = 24
"""Machine cards per page of the Machines page."""
Show = Literal["library", "other"]
PageNo = Annotated[int, Query(ge=1, le=MAX_ID)]


CHOSEN_TTL_S = 10.0


def _chosen(state: AppState, conn: Connection) -> dict[int, int]:
    return state.remember("chosen", CHOSEN_TTL_S, lambda: catalogue.times_chosen(conn=conn))


def _machines_page(
    request: Request,
    state: StateDep,
    user: User,
    extra: dict[str, Any],
    status: int = 200,
    show: Show = "library",
    page_no: int = 1,
) -> Response:
    library = state.library.get()
    with state.reader.connect() as conn:
        counts = catalogue.count_machines(conn=conn)
        n = counts[show == "library"]
        pages = max(1, math.ceil(n / PAGE_SIZE))
        if page_no > pages:
            raise NotFoundError(f"no page {page_no} of {show} machines: there are {pages}")
        cards = catalogue.machine_cards(
            conn=conn, library=library, chosen=_chosen(state, conn), in_library=show == "library",
            limit=PAGE_SIZE, offset=(page_no - 1) * PAGE_SIZE,
        )  # fmt: skip
    drawer(state.engine, state.reader).schedule(c.id for c in cards if not c.has_diagram)
    ctx: dict[str, Any] = {"cards": cards, "counts": counts, "show": show, "page_no": page_no,
                           "pages": pages, "errors": {}, "form": {}}  # fmt: skip
    ctx.update(extra)
    return page(request, "machines.html", ctx, user=user, active="machines", status=status)


@router.get("/machines")
def machines_page(
    request: Request, state: StateDep, user: User, show: Show = "library", page: PageNo = 1
) -> Response:
    """A page of cards (``PAGE_SIZE``) of the library's machines or of the others (``show``),
    each with its stored picture and state diagram; the upload form."""
    return _machines_page(request, state, user, {}, show=show, page_no=page)


async def _draw_diagram(state: AppState, machine_id: int) -> None:
    """Draw and store an uploaded machine's diagram, on a worker thread (the background drawer
    will, if this fails)."""
    try:
        await anyio.to_thread.run_sync(
            lambda: draw_missing_diagrams(state.engine, ids=[machine_id], reader=state.reader)
        )
    except SQLAlchemyError as exc:
        log.warning("state diagram of machine %s not drawn at upload: %s", machine_id, exc)


async def _text(value: Any) -> str:
    if isinstance(value, UploadFile):
        return (await value.read()).decode("utf-8", errors="replace")
    return value if isinstance(value, str) else ""


@router.post("/machines")
async def machines_upload(
    request: Request, state: StateDep, user: User, form: CheckedForm
) -> Response:
    """Upload a machine: validated, then stored; a bad field is shown at the field."""
    errors: dict[str, str] = {}
    name = forms.text(form, "name", errors, limit=128)
    pasted = forms.text(form, "machine", errors, limit=state.settings.max_body_bytes)
    text = (await _text(form.get("machine_file"))).strip() or pasted
    picture = form.get("picture")
    if "name" not in errors and not is_room_id(name):
        errors["name"] = forms.ROOM_RULE
    doc: Any = None
    try:
        doc = parse_json(text.encode())
        if not isinstance(doc, dict):
            errors["machine"] = "a JSON object (a fleetrec.machine/1 document)"
    except json.JSONDecodeError as exc:
        errors.setdefault("machine", f"not JSON: {json_problem(exc)}")
    png: bytes | None = None
    if isinstance(picture, UploadFile) and picture.filename:
        try:
            png = catalogue.check_picture(await picture.read())
        except InvalidError as exc:
            errors["picture"] = exc.detail.removeprefix("picture: ")
    if not errors:
        doc = {k: v for k, v in doc.items() if k != "format"}
        try:
            with change(state, user, "machine") as c:
                made = create_machine(conn=c.conn, name=name, doc=doc, picture=png)
                c.about(f"machine {made.machine_id}", name=name)
            await _draw_diagram(state, made.machine_id)
            return RedirectResponse(f"/ui/machines/{made.machine_id}", status_code=303)
        except ConflictError as exc:
            errors["name"] = exc.detail
        except InvalidError as exc:
            errors["machine"] = exc.detail.removeprefix("machine: ")
    values = {"name": name, "machine": text}
    return _machines_page(request, state, user, {"errors": errors, "form": values}, 422)


@router.get("/machines/{machine_id}")
def machine_page(request: Request, machine_id: MachineId, state: StateDep, user: User) -> Response:
    """One machine: its card, picture, state diagram and document."""
    with state.reader.connect() as conn:
        m = catalogue.machine_doc(
            conn=conn,
            library=state.library.get(),
            machine_id=machine_id,
            chosen=_chosen(state, conn),
        )
    if not m.card.has_diagram:
        drawer(state.engine, state.reader).schedule([machine_id])
    ctx = {"c": m.card, "doc": json.dumps(m.doc, indent=2)}
    return page(request, "machine.html", ctx, user=user, active="machines")


@router.get("/machines/{machine_id}/picture.png", dependencies=SIGNED_IN)
def machine_picture(request: Request, machine_id: MachineId, state: StateDep) -> Response:
    """The stored picture of a run of the machine (404 if none was drawn)."""
    with state.reader.connect() as conn:
        sha, pic = catalogue.machine_image(conn=conn, machine_id=machine_id, kind="picture")
    if pic is None:
        raise NotFoundError(f"machine {machine_id} has no stored picture")
    return stored_png(request, f"picture-{machine_id}-{sha[:16]}", pic)


@router.get("/machines/{machine_id}/diagram.png", dependencies=SIGNED_IN)
def machine_diagram(request: Request, machine_id: MachineId, state: StateDep) -> Response:
    """The machine's stored state diagram (ETag: the document's hash); one not drawn yet is a
    404 at once, and is drawn in the background."""
    with state.reader.connect() as conn:
        sha, png = catalogue.machine_image(conn=conn, machine_id=machine_id, kind="diagram")
    if png is None:
        drawer(state.engine, state.reader).schedule([machine_id])
        raise NotFoundError(f"the state diagram of machine {machine_id} is being drawn: reload")
    return stored_png(request, f"diagram-{machine_id}-{sha[:16]}", png)


@router.get("/matrix")
def matrix_page(request: Request, state: StateDep, user: User) -> Response:
    """R as a heatmap (a click on a cell opens its ratings)."""
    library = state.library.get()
    with state.reader.connect() as conn:
        tag = catalogue.matrix_tag(conn=conn, library=library)
        counts = catalogue.rating_matrix_size(conn=conn)
    ctx = {"tag": tag, "machines": len(library.machine_ids), **counts}
    return page(request, "matrix.html", ctx, user=user, active="matrix")


def _matrix(state: AppState) -> catalogue.Matrix:
    with state.reader.connect() as conn:
        return catalogue.rating_matrix(conn=conn, library=state.library.get())


@router.get("/matrix.png", dependencies=SIGNED_IN)
def matrix_chart(request: Request, state: StateDep) -> Response:
    """The heatmap (ETag: the library, the ratings' count and the last trial)."""
    with state.reader.connect() as conn:
        tag = catalogue.matrix_tag(conn=conn, library=state.library.get())

    def draw() -> bytes:
        m = _matrix(state)
        title = f"R: {m.build_rows} build rows, {len(m.room_ids) - m.build_rows} fleet rows"
        return heatmap_chart(m.R, m.build_rows, m.machine_ids, title)

    return chart_response(request, state, tag, draw)


@router.get("/matrix/cell")
def matrix_cell(
    request: Request,
    state: StateDep,
    user: User,
    room: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
    machine: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
) -> Response:
    """A cell's ratings: by ``room`` and ``machine`` ids, or by a click (``?x,y``) on the map."""
    if room is None or machine is None:
        found = re.fullmatch(r"(\d{1,5}),(\d{1,5})", request.url.query)
        if found is None:
            raise InvalidError("room and machine, or a click on the heatmap")
        m = _matrix(state)
        cell = heatmap_cell(int(found[1]), int(found[2]), len(m.room_ids), len(m.machine_ids))
        if cell is None:
            return RedirectResponse("/ui/matrix", status_code=303)
        room, machine = m.room_ids[cell[0]], m.machine_ids[cell[1]]
    with state.reader.connect() as conn:
        ctx = catalogue.cell_ratings(conn=conn, room_id=room, machine_id=machine)
    return page(request, "cell.html", ctx, user=user, active="matrix")


Horizon = Annotated[int | None, Query(ge=1, le=10**6)]


FLEET_WAIT_S = 0.25
"""How long a page waits for the fleet's regret to be reckoned, before it says it is being."""
_RECKONER = Lane("fleet-regret")
"""The process's one thread that reckons the fleet's regret (one reckoning at a time)."""


def _fleet_regret(
    state: AppState, conn: Connection, horizon: int | None, wait_s: float | None = None
) -> tuple[str, results.FleetRegret | None]:
    """The fleet's regret and its ETag, recomputed only when a trial, a room or the bank is new:
    from the bank's best means (read again only when the bank changes) and the fleet's trials
    kept in memory (``results.FleetTrials``: only the new trials are read). A reckoning is done
    on the reckoner's thread; None if it takes longer than ``wait_s`` (``FLEET_WAIT_S``; it goes
    on)."""
    bank_tag = results.bank_tag(conn=conn)
    tag = f"{bank_tag}-{results.rooms_tag(conn=conn)}"
    full = f"{tag}-{last_trial_id(conn=conn)}-{horizon or 0}"
    done: results.FleetRegret | None = kept(state, "fleet-regret", full)
    if done is not None:
        return full, done

    def reckon() -> results.FleetRegret:
        with state.reader.connect() as c:
            bank = keyed(state, "bank", bank_tag, lambda: results.bank_best(conn=c))
            oracle = keyed(state, "oracle", tag, lambda: results.oracles(conn=c, bank=bank))
            trials = keyed(state, "fleet-trials", "", results.FleetTrials)
            return keyed(
                state, "fleet-regret", full, lambda: trials.refresh(c, oracle).regret(horizon)
            )

    wait = FLEET_WAIT_S if wait_s is None else wait_s
    return full, _RECKONER.within(state, full, reckon, wait)


def stop_reckoning(state: AppState, timeout_s: float = 30.0) -> None:
    """Wait for the app's reckonings, at its shutdown, before its engines are disposed."""
    _RECKONER.settle(state, timeout_s)


def start_reckoning(state: AppState) -> None:
    """Begin the fleet's regret in the background (the console's start-up): the strategies
    page's first visit then finds it reckoned, or nearly, where a reckoning of a large fleet's
    trials takes longer than the page waits (``FLEET_WAIT_S``)."""
    with state.reader.connect() as conn:
        _fleet_regret(state, conn, None, wait_s=0.0)


def _by_regret(strategies: dict[str, dict[str, Any]]) -> list[tuple[str, dict[str, Any]]]:
    def key(kv: tuple[str, dict[str, Any]]) -> tuple[bool, float, str]:
        final = kv[1]["final_regret"]
        return final is None, final or 0.0, kv[0]

    return sorted(strategies.items(), key=key)


@router.get("/strategies")
def strategies_page(
    request: Request,
    state: StateDep,
    user: User,
    result: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
    horizon: Horizon = None,
) -> Response:
    """The fleet's regret per strategy from its trials, an uploaded evaluate result, the form."""
    return _strategies(request, state, user, result, {}, {}, horizon=horizon)


def _strategies(
    request: Request,
    state: StateDep,
    user: User,
    result: int | None,
    errors: dict[str, str],
    form: dict[str, str],
    status: int = 200,
    horizon: int | None = None,
) -> Response:
    with state.reader.connect() as conn:
        listed = results.evaluations(conn=conn)
        chosen = result or (listed[0][0] if listed else None)
        ev = results.evaluation(conn=conn, evaluation_id=chosen) if chosen else None
        fleet_tag, fleet = _fleet_regret(state, conn, horizon)
    table = _by_regret(ev.strategies) if ev is not None else []
    ctx = {"listed": listed, "ev": ev, "table": table, "errors": errors, "form": form,
           "fleet": fleet, "fleet_table": _by_regret(fleet.strategies) if fleet else [],
           "fleet_tag": fleet_tag[-24:], "horizon": horizon}  # fmt: skip
    return page(request, "strategies.html", ctx, user=user, active="strategies", status=status)


@router.get("/strategies/fleet.png", dependencies=SIGNED_IN)
def fleet_chart(request: Request, state: StateDep, horizon: Horizon = None) -> Response:
    """The fleet's regret curves (ETag: the bank, the rooms, the newest trial, the horizon)."""
    with state.reader.connect() as conn:
        tag, fleet = _fleet_regret(state, conn, horizon, wait_s=charts.WAIT_S)
    if fleet is None:
        return charts.placeholder_response()
    curves = {n: s["curve"] for n, s in fleet.strategies.items() if s["curve"]}
    title = f"the fleet's trials: {fleet.counted} rooms, at trial {fleet.horizon}"
    return chart_response(
        request, state, f"fleet-regret-{tag}", lambda: regret_chart(curves, title)
    )


@router.post("/strategies")
async def strategies_upload(
    request: Request, state: StateDep, user: User, form: CheckedForm
) -> Response:
    """Upload a result JSON of ``fleetrec evaluate`` (or ``fleetrec demo``'s demo.json)."""
    errors: dict[str, str] = {}
    label = forms.label(form, "label", errors, required=True)
    text = await _text(form.get("result"))
    if not text.strip():
        errors["result"] = "choose a result JSON file"
    if not errors:
        try:
            with change(state, user, "evaluation") as c:
                new = results.store_evaluation(conn=c.conn, text=text, label=label)
                c.about(f"evaluation {new}", label=label)
            return RedirectResponse(f"/ui/strategies?result={new}", status_code=303)
        except InvalidError as exc:
            errors["result"] = exc.detail
    return _strategies(request, state, user, None, errors, {"label": label}, 422)


@router.get("/strategies/{evaluation_id}/regret.png", dependencies=SIGNED_IN)
def strategies_chart(
    request: Request,
    evaluation_id: Annotated[int, Path(ge=1, le=MAX_ID)],
    state: StateDep,
) -> Response:
    """The uploaded result's regret curves (an uploaded result never changes)."""
    with state.reader.connect() as conn:
        ev = results.evaluation(conn=conn, evaluation_id=evaluation_id)
    curves = {name: s["curve"] for name, s in ev.strategies.items()}
    title = f"{ev.label}: {ev.rooms} rooms, {ev.trials} trials"
    return chart_response(
        request, state, f"regret-{evaluation_id}", lambda: regret_chart(curves, title)
    )
