"""Browser sessions of the operators' console: a random id in a cookie, stored hashed.

A session belongs to an operator token and ends at its expiry, at logout, or when its token is
revoked (revoking deletes the token's sessions, and a session's look-up checks its token too).
Its CSRF token is derived from the session id, so it needs no storage and no one without the
cookie can compute it.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import secrets

from sqlalchemy import Connection, bindparam, delete, insert, select

from server.db import Token, UiSession
from server.errors import ForbiddenError
from server.services.principals import Principal
from server.services.tokens import token_principal


def _hash(session_id: str) -> str:
    return hashlib.sha256(b"session:" + session_id.encode()).hexdigest()


def csrf_token(session_id: str) -> str:
    """The CSRF token of a session (or of a login form's pre-session id)."""
    return hashlib.sha256(b"csrf:" + session_id.encode()).hexdigest()[:40]


def csrf_ok(session_id: str, sent: str | None) -> bool:
    """Whether ``sent`` is the CSRF token of ``session_id`` (compared in constant time)."""
    return sent is not None and hmac.compare_digest(csrf_token(session_id), sent)


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def create_session(*, conn: Connection, token: str, ttl_s: float) -> tuple[str, Principal]:
    """Log in with an operator token: a new session id (401 unknown/revoked, 403 robot)."""
    principal = token_principal(conn=conn, token=token.strip())
    if not principal.is_operator:
        raise ForbiddenError("robot tokens cannot log in to the console")
    session_id = secrets.token_urlsafe(32)
    conn.execute(
        insert(UiSession).values(
            id_hash=_hash(session_id),
            token_id=principal.token_id,
            expires_at=_now() + dt.timedelta(seconds=ttl_s),
        )
    )
    return session_id, principal


_LOOKUP = (
    select(Token.id, Token.role, Token.label)
    .join(UiSession, UiSession.token_id == Token.id)
    .where(
        UiSession.id_hash == bindparam("id_hash"),
        UiSession.expires_at > bindparam("now"),
        Token.revoked_at.is_(None),
    )
)


def session_principal(*, conn: Connection, session_id: str | None) -> Principal | None:
    """The operator of a live session, or None (unknown, expired, or its token revoked)."""
    if not session_id:
        return None
    row = conn.execute(_LOOKUP, {"id_hash": _hash(session_id), "now": _now()}).first()
    if row is None:
        return None
    return Principal(role=str(row.role), token_id=int(row.id), label=row.label)


def end_session(*, conn: Connection, session_id: str) -> None:
    """Log out: forget the session."""
    conn.execute(delete(UiSession).where(UiSession.id_hash == _hash(session_id)))


def end_expired(*, conn: Connection) -> int:
    """Delete expired sessions; how many."""
    return int(conn.execute(delete(UiSession).where(UiSession.expires_at <= _now())).rowcount)
