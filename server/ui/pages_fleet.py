"""The console's fleet pages: the overview, the rooms list (and its CSV), a room."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import RedirectResponse, Response

from recommend import STRATEGIES
from server.deps import AppState, StateDep
from server.errors import DomainError, NotFoundError
from server.services import (
    SORTS,
    RoomQuery,
    RoomSummary,
    activity,
    catalogue,
    count_rooms,
    get_room,
    room_decisions,
    room_history,
    room_summaries,
    room_summary,
    room_trial_rows,
    set_strategy,
    trial_count_and_last,
)
from server.ui import forms
from server.ui.auth import SIGNED_IN, CheckedForm, User
from server.ui.changes import change
from server.ui.charts import chart_response, coverage_chart, machine_colour, stored_png
from server.ui.render import page

router = APIRouter(prefix="/ui", include_in_schema=False)
PAGE_SIZES = (20, 50, 100, 200)


COUNTS_TTL_S = 5.0
"""Seconds the overview keeps its whole-table counts (it refreshes itself every 10 s)."""


def _overview(state: AppState) -> dict[str, Any]:
    statuses = state.metrics.status_counts()
    with state.reader.connect() as conn:
        return {
            "counts": state.remember(
                "overview-counts", COUNTS_TTL_S, lambda: activity.counts(conn=conn)
            ),
            "per_minute": activity.trials_per_minute(conn=conn),
            "decisions": activity.recent_decisions(conn=conn),
            "reports": activity.recent_reports(conn=conn),
            "n4xx": sum(n for code, n in statuses.items() if "400" <= code < "500"),
            "n5xx": sum(n for code, n in statuses.items() if code >= "500"),
        }


@router.get("/")
def overview(request: Request, state: StateDep, user: User) -> Response:
    """Rooms by split, machines, trials, their rate, recent decisions and reports, errors."""
    return page(request, "overview.html", _overview(state), user=user, active="overview")


@router.get("/overview/panel")
def overview_panel(request: Request, state: StateDep, user: User) -> Response:
    """The overview's figures alone (htmx refreshes them every few seconds)."""
    return page(request, "overview_panel.html", _overview(state), user=user)


Text = Annotated[str | None, Query(max_length=128)]


@dataclass(frozen=True)
class RoomFilters:
    """The rooms pages' filters, sort and page number, from the query string."""

    split: str
    strategy: str
    name: str
    sort: str
    desc: bool
    page_no: int

    def query(self, size: int) -> RoomQuery:
        """The service's query for a page of ``size`` rooms."""
        return RoomQuery(
            split=self.split or None,
            strategy=self.strategy or None,
            name=self.name or None,
            sort=self.sort,
            descending=self.desc,
            limit=size,
            offset=(self.page_no - 1) * size,
        )


def room_filters(
    split: Text = None,
    strategy: Text = None,
    name: Text = None,
    sort: Annotated[str, Query(max_length=16)] = "id",
    desc: bool = False,
    page_no: Annotated[int, Query(ge=1, le=10**6, alias="page")] = 1,
) -> RoomFilters:
    """The filters of a rooms page's query string (empty strings where none is given)."""
    return RoomFilters(split or "", strategy or "", name or "", sort, desc, page_no)


Filters = Annotated[RoomFilters, Depends(room_filters)]


@router.get("/rooms")
def rooms(
    request: Request,
    state: StateDep,
    user: User,
    filters: Filters,
    size: Annotated[int, Query(ge=1, le=200)] = 50,
) -> Response:
    """One row per room: sort, filter, page."""
    query = filters.query(size)
    library = state.library.get()
    with state.reader.connect() as conn:
        total = count_rooms(conn=conn, query=query, settings=state.settings)
        rows = room_summaries(
            conn=conn,
            library=library,
            settings=state.settings,
            query=query,
            counts=state.trial_counts,
            cache=state.summaries,
        )
    params = {
        "split": filters.split,
        "strategy": filters.strategy,
        "name": filters.name,
        "sort": filters.sort,
        "desc": filters.desc,
        "size": size,
    }
    return page(
        request,
        "rooms.html",
        {
            "rows": rows,
            "total": total,
            "page_no": filters.page_no,
            "size": size,
            "params": params,
            "pages": max(1, math.ceil(total / size)),
            "sorts": SORTS,
            "sizes": PAGE_SIZES,
            "strategies": sorted(STRATEGIES),
            "qs": _qs,
        },
        user=user,
        active="rooms",
    )


def _qs(params: dict[str, Any], **changes: Any) -> str:
    from urllib.parse import urlencode

    merged = {**params, **changes}
    return urlencode(
        {k: ("1" if v is True else v) for k, v in merged.items() if v not in ("", None, False)}
    )


CSV_COLUMNS = (
    "room_id",
    "split",
    "strategy",
    "trials",
    "best_machine_id",
    "best_mean",
    "predicted_machine_id",
    "predicted_mean",
    "last_trial_at",
)


def csv_rows(rows: list[RoomSummary]) -> str:
    """The rooms page's rows as CSV."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(CSV_COLUMNS)
    for r in rows:
        b = r.best_measured
        w.writerow(
            [
                r.room.name,
                r.room.split,
                r.strategy,
                r.trials,
                b.machine_id if b else "",
                f"{b.mean:.6f}" if b else "",
                r.predicted_machine_id or "",
                "" if r.predicted_mean is None else f"{r.predicted_mean:.6f}",
                r.last_trial_at.isoformat() if r.last_trial_at else "",
            ]
        )
    return buf.getvalue()


@router.get("/rooms.csv", dependencies=SIGNED_IN)
def rooms_csv(
    state: StateDep,
    filters: Filters,
    size: Annotated[int, Query(ge=1, le=10_000)] = 50,
) -> Response:
    """The rows of a rooms page, as CSV (``size`` up to 10,000 rooms for more at once)."""
    query = filters.query(size)
    with state.reader.connect() as conn:
        rows = room_summaries(
            conn=conn,
            library=state.library.get(),
            settings=state.settings,
            query=query,
            counts=state.trial_counts,
            cache=state.summaries,
        )
    return Response(
        csv_rows(rows),
        media_type="text/csv",
        headers={"Content-Disposition": 'attachment; filename="rooms.csv"'},
    )


def _room_context(state: AppState, name: str) -> dict[str, Any]:
    library = state.library.get()
    with state.reader.connect() as conn:
        summary = room_summary(
            conn=conn, library=library, settings=state.settings, name=name, cache=state.summaries
        )
        if summary is None:
            raise NotFoundError(f"no room {name!r}")
        h = room_history(conn=conn, room_id=summary.room.id, library=library)
        decisions = room_decisions(conn=conn, room_id=summary.room.id)
        room_map = catalogue.room_map(conn=conn, room_id=summary.room.id)
    measured = {m.machine_id: m for m in summary.machines}
    predictions: list[dict[str, Any]] = []
    if library.machine_ids:
        p = library.predictor.predict(h.means, exclude=h.own_row)
        for j, m in enumerate(library.machine_ids):
            predictions.append(
                {
                    "machine_id": m,
                    "mean": float(p.mean[j]),
                    "sd": float(np.sqrt(max(p.var[j], 0.0))),
                    "measured": measured.get(m),
                    "colour": machine_colour(m),
                }
            )
        predictions.sort(key=lambda r: -r["mean"])
    return {
        "s": summary,
        "predictions": predictions,
        "decisions": decisions,
        "last_pick": decisions[0].machine_id if decisions else None,
        "chart_tag": summary.trials,
        "strategies": sorted(STRATEGIES),
        "params": summary.room.params,
        "map": room_map,
    }


@router.get("/rooms/{name}")
def room_page(request: Request, name: str, state: StateDep, user: User) -> Response:
    """A room: its coverage chart, the kNN's view of every machine, its decisions, its strategy."""
    return page(request, "room.html", _room_context(state, name), user=user, active="rooms")


@router.get("/rooms/{name}/coverage.png", dependencies=SIGNED_IN)
def room_chart(request: Request, name: str, state: StateDep) -> Response:
    """Coverage per trial coloured by machine, best so far (ETag: trial count and last trial)."""
    with state.reader.connect() as conn:
        room = get_room(conn=conn, name=name)
        n, last = trial_count_and_last(conn=conn, room_id=room.id)

    def draw() -> bytes:
        with state.reader.connect() as conn:
            trials = room_trial_rows(conn=conn, room_id=room.id)
        return coverage_chart(trials, f"{name}: coverage per trial")

    return chart_response(request, state, f"room-{room.id}-{n}-{last or 0}", draw)


@router.get("/rooms/{name}/map.png", dependencies=SIGNED_IN)
def room_map_picture(request: Request, name: str, state: StateDep) -> Response:
    """The stored run of the room's best machine on its map (404 if none was drawn)."""
    with state.reader.connect() as conn:
        room = get_room(conn=conn, name=name)
        sha = catalogue.room_map(conn=conn, room_id=room.id).sha256
    if sha is None:
        raise NotFoundError(f"room {name!r} has no stored picture of its map")
    with state.reader.connect() as conn:
        png = catalogue.room_map_png(conn=conn, room_id=room.id)
    return stored_png(request, f"map-{room.id}-{sha[:16]}", png)


def _float_field(form: CheckedForm, key: str, errors: dict[str, str]) -> float | None:
    raw = forms.text(form, key, errors, limit=64)
    if not raw:
        return None
    try:
        value = float(raw)
    except ValueError:
        errors[key] = "a number, please"
        return None
    if not math.isfinite(value) or value < 0:
        errors[key] = "a finite number >= 0"
    return value


@router.post("/rooms/{name}/strategy")
def room_strategy(
    request: Request, name: str, state: StateDep, user: User, form: CheckedForm
) -> Response:
    """Change a room's strategy (after the form's confirmation); errors shown at the field."""
    errors: dict[str, str] = {}
    strategy = forms.text(form, "strategy", errors, limit=64)
    if strategy not in STRATEGIES:
        errors["strategy"] = f"one of {', '.join(sorted(STRATEGIES))}"
    params = {
        k: v for k in ("c", "noise_floor") if (v := _float_field(form, k, errors)) is not None
    }
    if forms.text(form, "confirm", errors, limit=8) != "yes":
        errors["confirm"] = "tick to confirm the change"
    if not errors:
        try:
            with change(state, user, "strategy") as c:
                room = get_room(conn=c.conn, name=name)
                set_strategy(
                    conn=c.conn,
                    room=room,
                    strategy=str(strategy),
                    params=params,
                    config=state.settings.recommender,
                )
                c.about(name, strategy=strategy, params=params)
        except NotFoundError:
            raise
        except DomainError as exc:
            errors["strategy"] = exc.detail
    if errors:
        ctx = _room_context(state, name)
        shown = {k: forms.text(form, k, {}, limit=64) for k in ("strategy", "c", "noise_floor")}
        ctx.update(errors=errors, form=shown)
        return page(request, "room.html", ctx, user=user, active="rooms", status=422)
    return RedirectResponse(f"/ui/rooms/{name}?changed=1", status_code=303)
