"""Who calls: the caller a token or a console session authenticates as, and what it may do.

Its own module, so that the rooms and the tokens services both use it without importing each
other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from server.errors import ForbiddenError

NOT_YOURS = "this token may not act for that room"


@dataclass(frozen=True)
class Principal:
    """Who calls: an operator, or a robot with the rooms (ids) it may use."""

    role: str
    room_ids: frozenset[int] = field(default_factory=frozenset)
    token_id: int | None = None
    label: str | None = None

    @property
    def actor(self) -> str:
        """How the audit log names this caller: the token's label, else its id."""
        return self.label or (f"token {self.token_id}" if self.token_id is not None else "?")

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
