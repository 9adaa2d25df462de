"""Bearer tokens: created once, stored as their SHA-256, robots bound to rooms."""

from __future__ import annotations

import datetime as dt
import hashlib
import secrets
from collections.abc import Collection
from dataclasses import dataclass

from sqlalchemy import Connection, delete, func, insert, select, update
from sqlalchemy.ext.asyncio import AsyncConnection

from server.db import Room, Token, TokenRoom, UiSession
from server.errors import NotFoundError, UnauthorizedError
from server.services.principals import Principal
from server.services.rooms import ensure_room

TOKEN_PREFIX = "frt_"
"""How every token begins (secret scanners can tell them)."""
REVOKED = "unknown or revoked token"
"""What a caller hears of a token that is not (or no longer) valid."""


def hash_token(token: str) -> str:
    """The stored form of a token."""
    return hashlib.sha256(token.encode()).hexdigest()


def create_token(
    *, conn: Connection, role: str, room_names: list[str] | None = None, label: str | None = None
) -> str:
    """Store a new token and return it; a robot token for an unknown room registers the room."""
    return create_token_row(conn=conn, role=role, room_names=room_names, label=label)[1]


def create_token_row(
    *, conn: Connection, role: str, room_names: list[str] | None = None, label: str | None = None
) -> tuple[int, str]:
    """Store a new token; its id and the token itself (shown once, stored hashed)."""
    if role not in ("robot", "operator"):
        raise ValueError(f"role must be robot or operator, not {role!r}")
    names = list(dict.fromkeys(room_names or []))
    if role == "robot" and not names:
        raise ValueError("a robot token needs at least one room")
    token = TOKEN_PREFIX + secrets.token_urlsafe(32)
    token_id = conn.execute(
        insert(Token)
        .values(token_hash=hash_token(token), role=role, label=label)
        .returning(Token.id)
    ).scalar_one()
    for name in names:
        room_id = ensure_room(conn=conn, name=name)
        conn.execute(insert(TokenRoom).values(token_id=token_id, room_id=room_id))
    return int(token_id), token


def authenticate(*, conn: Connection, authorization: str | None) -> Principal:
    """The principal of an ``Authorization: Bearer ...`` header."""
    if not authorization or not authorization.lower().startswith("bearer "):
        raise UnauthorizedError("a bearer token is required")
    return token_principal(conn=conn, token=authorization[7:].strip())


def token_principal(*, conn: Connection, token: str) -> Principal:
    """The principal of a token itself (401 if unknown or revoked)."""
    row = conn.execute(
        select(Token.id, Token.role, Token.label, Token.revoked_at).where(
            Token.token_hash == hash_token(token)
        )
    ).first()
    if row is None or row.revoked_at is not None:
        raise UnauthorizedError(REVOKED)
    rooms: frozenset[int] = frozenset()
    if row.role == "robot":
        rooms = frozenset(
            int(r)
            for r in conn.execute(
                select(TokenRoom.room_id).where(TokenRoom.token_id == row.id)
            ).scalars()
        )
    return Principal(role=str(row.role), room_ids=rooms, token_id=int(row.id), label=row.label)


async def revoked_among(conn: AsyncConnection, token_ids: Collection[int]) -> set[int]:
    """Which of ``token_ids`` are revoked, read in the caller's transaction (one indexed query).

    The hot path's batch asks this of the tokens of its jobs, so a token revoked before the batch
    began is refused however fresh its cached principal is."""
    if not token_ids:
        return set()
    rows = await conn.execute(
        select(Token.id).where(Token.id.in_(sorted(token_ids)), Token.revoked_at.is_not(None))
    )
    return {int(i) for i in rows.scalars()}


@dataclass(frozen=True)
class TokenInfo:
    """A stored token as operators see it (never the token itself)."""

    id: int
    label: str | None
    role: str
    room_ids: list[str]
    created_at: dt.datetime
    revoked_at: dt.datetime | None


def list_tokens(*, conn: Connection, limit: int = 1000, offset: int = 0) -> list[TokenInfo]:
    """Tokens, newest first, each with its rooms' names (two queries)."""
    rows = conn.execute(
        select(Token.id, Token.label, Token.role, Token.created_at, Token.revoked_at)
        .order_by(Token.id.desc())
        .limit(limit)
        .offset(offset)
    ).all()
    ids = [int(r.id) for r in rows]
    rooms: dict[int, list[str]] = {}
    if ids:
        q = (
            select(TokenRoom.token_id, Room.name)
            .join(Room, Room.id == TokenRoom.room_id)
            .where(TokenRoom.token_id.in_(ids))
            .order_by(Room.name)
        )
        for token_id, name in conn.execute(q):
            rooms.setdefault(int(token_id), []).append(str(name))
    return [
        TokenInfo(int(r.id), r.label, str(r.role), rooms.get(int(r.id), []), r.created_at,
                  r.revoked_at)
        for r in rows
    ]  # fmt: skip


def revoke_token(*, conn: Connection, token_id: int) -> TokenInfo:
    """Revoke a token and end its browser sessions (404 if there is no such token)."""
    found = conn.execute(select(Token.id).where(Token.id == token_id)).first()
    if found is None:
        raise NotFoundError(f"no token {token_id}")
    conn.execute(
        update(Token)
        .where(Token.id == token_id, Token.revoked_at.is_(None))
        .values(revoked_at=func.now())
    )
    conn.execute(delete(UiSession).where(UiSession.token_id == token_id))
    row = conn.execute(
        select(Token.id, Token.label, Token.role, Token.created_at, Token.revoked_at).where(
            Token.id == token_id
        )
    ).one()
    names = [
        str(n)
        for n in conn.execute(
            select(Room.name)
            .join(TokenRoom, TokenRoom.room_id == Room.id)
            .where(TokenRoom.token_id == token_id)
            .order_by(Room.name)
        ).scalars()
    ]
    return TokenInfo(int(row.id), row.label, str(row.role), names, row.created_at, row.revoked_at)
