"""machines' state diagrams drawn once and stored; machines listed by kind in id order

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-24 09:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply this revision (the diagrams themselves are drawn by ``fleetrec db upgrade``, the
    build, an upload, or the console's background drawer: never here)."""
    op.add_column("machines", sa.Column("diagram", sa.LargeBinary(), nullable=True))
    op.create_index("ix_machines_kind", "machines", ["in_library", "id"], unique=False)


def downgrade() -> None:
    """Revert this revision (in place, as 0005 does)."""
    op.drop_index("ix_machines_kind", table_name="machines")
    op.drop_column("machines", "diagram")
