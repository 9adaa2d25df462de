"""The console's administration pages: activity, tokens, audit."""

from __future__ import annotations

import math
from typing import Annotated, Any

from fastapi import APIRouter, Path, Query, Request
from fastapi.responses import RedirectResponse, Response

from formats import MAX_ID, is_room_id
from server.deps import StateDep
from server.errors import InvalidError
from server.services import (
    ACTIONS,
    activity,
    create_token_row,
    list_audit,
    list_tokens,
    revoke_token,
)
from server.ui import forms
from server.ui.auth import CheckedForm, User
from server.ui.changes import change
from server.ui.render import page

router = APIRouter(prefix="/ui", include_in_schema=False)


@router.get("/activity")
def activity_page(
    request: Request,
    state: StateDep,
    user: User,
    quiet_min: Annotated[float | None, Query(gt=0, le=10**6)] = None,
) -> Response:
    """Open decisions with no report after a while (quiet robots), busy rooms, rejections."""
    older_s = quiet_min * 60 if quiet_min is not None else state.settings.ui_quiet_s
    with state.reader.connect() as conn:
        quiet = activity.quiet_decisions(conn=conn, older_s=older_s)
        rates = activity.room_rates(conn=conn)
    ctx = {
        "quiet": quiet,
        "quiet_min": older_s / 60,
        "rates": rates,
        "rejected": state.metrics.rejected(),
        "window": activity.WINDOW,
    }
    return page(request, "activity.html", ctx, user=user, active="activity")


def _tokens_page(
    request: Request, state: StateDep, user: User, extra: dict[str, Any], status: int = 200
) -> Response:
    with state.reader.connect() as conn:
        tokens = list_tokens(conn=conn)
    ctx: dict[str, Any] = {"tokens": tokens, "errors": {}, "form": {}, "created": None}
    ctx.update(extra)
    return page(request, "tokens.html", ctx, user=user, active="tokens", status=status)


@router.get("/tokens")
def tokens_page(request: Request, state: StateDep, user: User) -> Response:
    """Tokens: label, role, rooms, created, revoked; the create form."""
    return _tokens_page(request, state, user, {})


def _rooms_problem(role: str, rooms: list[str]) -> str | None:
    """What is wrong with a new token's rooms, if anything (the API's rule)."""
    bad = [r for r in rooms if not is_room_id(r)]
    if bad:
        return f"not a room id: {bad[0]!r}"
    if role == "robot" and not rooms:
        return "a robot token needs at least one room"
    if role == "operator" and rooms:
        return "operator tokens are not bound to rooms"
    if len(rooms) > 1000:
        return "at most 1,000 rooms"
    return None


@router.post("/tokens")
def tokens_create(request: Request, state: StateDep, user: User, form: CheckedForm) -> Response:
    """Create a token: the secret is shown once, on the page this answers."""
    import re

    errors: dict[str, str] = {}
    values = {
        "role": forms.text(form, "role", errors),
        "label": forms.label(form, "label", errors),
        "rooms": forms.text(form, "rooms", errors, forms.MAX_ROOMS_FIELD),
    }
    if values["role"] not in ("robot", "operator"):
        errors["role"] = "robot or operator"
    rooms = [r for r in re.split(r"[\s,]+", values["rooms"]) if r]
    if "rooms" not in errors and (problem := _rooms_problem(values["role"], rooms)):
        errors["rooms"] = problem
    if errors:
        return _tokens_page(request, state, user, {"errors": errors, "form": values}, 422)
    with change(state, user, "token.create") as c:
        token_id, token = create_token_row(
            conn=c.conn, role=values["role"], room_names=rooms, label=values["label"] or None
        )
        c.about(f"token {token_id}", role=values["role"], label=values["label"] or None)
    created = {"id": token_id, "token": token, "role": values["role"]}
    return _tokens_page(request, state, user, {"created": created}, 201)


@router.post("/tokens/{token_id}/revoke")
def tokens_revoke(
    token_id: Annotated[int, Path(ge=1, le=MAX_ID)],
    state: StateDep,
    user: User,
    form: CheckedForm,
) -> Response:
    """Revoke a token; its sessions end (this one too, if it is the caller's own)."""
    del form
    with change(state, user, "token.revoke") as c:
        info = revoke_token(conn=c.conn, token_id=token_id)
        c.about(f"token {token_id}", label=info.label)
    state.tokens.clear()
    return RedirectResponse("/ui/tokens", status_code=303)


@router.get("/audit")
def audit_page(
    request: Request,
    state: StateDep,
    user: User,
    action: Annotated[str | None, Query(max_length=32)] = None,
    page_no: Annotated[int, Query(ge=1, le=10**6, alias="page")] = 1,
) -> Response:
    """Who changed a strategy, uploaded a machine, created or revoked a token, and when."""
    size = 100
    if action and action not in ACTIONS:
        raise InvalidError(f"action: one of {', '.join(ACTIONS)}")
    with state.reader.connect() as conn:
        total, rows = list_audit(
            conn=conn, action=action or None, limit=size, offset=(page_no - 1) * size
        )
    ctx = {
        "rows": rows,
        "total": total,
        "page_no": page_no,
        "pages": max(1, math.ceil(total / size)),
        "actions": ACTIONS,
        "action": action or "",
    }
    return page(request, "audit.html", ctx, user=user, active="audit")
