"""Bearer tokens: created once, stored as their SHA-256, robots bound to rooms."""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass, field

from sqlalchemy import Connection, insert, select

from server.db.models import Room, Token, TokenRoom
from server.errors import ForbiddenError, UnauthorizedError
from server.services.rooms import ensure_room

TOKEN_PREFIX = "frt_"
NOT_YOURS = "this token may not act for that room"
"""What a robot hears of a room that is not its own, whether or not it exists."""


def hash_token(token: str) -> str:
    """The stored form of a token."""
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass(frozen=True)
class Principal:
    """Who calls: an operator, or a robot with the rooms (ids) it may use."""

    role: str
    room_ids: frozenset[int] = field(default_factory=frozenset)

    @property
    def is_operator(self) -> bool:
        """Operators may do everything."""
        return self.role == "operator"

    def require_operator(self) -> None:
        """Refuse robots."""
        if not self.is_operator:
            raise ForbiddenError("this needs an operator token")

    def require_room(self, room_id: int) -> None:
        """Refuse a robot outside its rooms."""
        self.require_operator_or_room(room_id)

    def require_operator_or_room(self, room_id: int | None) -> None:
        """Refuse a robot outside its rooms; ``None``: a room that does not exist."""
        if not self.is_operator and (room_id is None or room_id not in self.room_ids):
            raise ForbiddenError(NOT_YOURS)


def create_token(
    *, conn: Connection, role: str, room_names: list[str] | None = None, label: str | None = None
) -> str:
    """Store a new token and return it; a robot token for an unknown room registers the room."""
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
    return token


def authenticate(*, conn: Connection, authorization: str | None) -> Principal:
    """The principal of an ``Authorization: Bearer ...`` header."""
    if not authorization or not authorization.lower().startswith("bearer "):
        raise UnauthorizedError("a bearer token is required")
    token = authorization[7:].strip()
    row = conn.execute(
        select(Token.id, Token.role, Token.revoked_at).where(Token.token_hash == hash_token(token))
    ).first()
    if row is None or row.revoked_at is not None:
        raise UnauthorizedError("unknown or revoked token")
    rooms: frozenset[int] = frozenset()
    if row.role == "robot":
        rooms = frozenset(
            int(r)
            for r in conn.execute(
                select(TokenRoom.room_id).where(TokenRoom.token_id == row.id)
            ).scalars()
        )
    return Principal(role=str(row.role), room_ids=rooms)


def room_names(*, conn: Connection, ids: frozenset[int]) -> list[str]:
    """Names of room ids, sorted."""
    if not ids:
        return []
    rows = conn.execute(select(Room.name).where(Room.id.in_(sorted(ids)))).scalars()
    return sorted(str(r) for r in rows)
