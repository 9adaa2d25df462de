"""the features of a room's map (formats.mapfeatures), computed once when the room is stored

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16 11:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply this revision."""
    op.add_column("rooms", sa.Column("features", sa.Text(), nullable=True))


def downgrade() -> None:
    """Revert this revision (in place: SQLite >= 3.35 drops a plain column without copying
    ``rooms``, which a batch copy could not do while other tables' foreign keys point at it)."""
    op.drop_column("rooms", "features")
