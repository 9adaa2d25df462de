"""room_machine_stats: per (room, machine) count, sum and sum of squares, kept by a trigger

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-16 06:40:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TINY = "1e-150"
"""Below this a coverage's square underflows to 0 in float8, which PostgreSQL refuses."""

_SQ = f"CASE WHEN abs({{c}}) < {TINY} THEN 0.0 ELSE {{c}} * {{c}} END"

_UPSERT = """
INSERT INTO room_machine_stats (room_id, machine_id, n, total, total_sq)
VALUES (NEW.room_id, NEW.machine_id, 1, NEW.coverage, {sq})
ON CONFLICT (room_id, machine_id) DO UPDATE SET
    n = room_machine_stats.n + 1,
    total = room_machine_stats.total + excluded.total,
    total_sq = room_machine_stats.total_sq + excluded.total_sq
""".format(sq=_SQ.format(c="NEW.coverage"))

_SQLITE_TRIGGER = f"""
CREATE TRIGGER trials_room_machine_stats AFTER INSERT ON trials
FOR EACH ROW BEGIN {_UPSERT}; END
"""

_PG_FUNCTION = f"""
CREATE FUNCTION trials_room_machine_stats() RETURNS trigger AS $$
BEGIN
{_UPSERT};
RETURN NEW;
END
$$ LANGUAGE plpgsql
"""

_PG_TRIGGER = """
CREATE TRIGGER trials_room_machine_stats AFTER INSERT ON trials
FOR EACH ROW EXECUTE FUNCTION trials_room_machine_stats()
"""

_BACKFILL = """
INSERT INTO room_machine_stats (room_id, machine_id, n, total, total_sq)
SELECT room_id, machine_id, count(*), sum(coverage), sum({sq})
FROM trials GROUP BY room_id, machine_id
""".format(sq=_SQ.format(c="coverage"))


def upgrade() -> None:
    """Apply this revision."""
    op.create_table(
        "room_machine_stats",
        sa.Column("room_id", sa.Integer(), nullable=False),
        sa.Column("machine_id", sa.Integer(), nullable=False),
        sa.Column("n", sa.Integer(), nullable=False),
        sa.Column("total", sa.Float(), nullable=False),
        sa.Column("total_sq", sa.Float(), nullable=False),
        sa.ForeignKeyConstraint(["machine_id"], ["machines.id"]),
        sa.ForeignKeyConstraint(["room_id"], ["rooms.id"]),
        sa.PrimaryKeyConstraint("room_id", "machine_id"),
    )
    if op.get_bind().dialect.name == "postgresql":
        op.execute(_PG_FUNCTION)
        op.execute(_PG_TRIGGER)
    else:
        op.execute(_SQLITE_TRIGGER)
    op.execute(_BACKFILL)


def downgrade() -> None:
    """Revert this revision."""
    op.execute(
        "DROP TRIGGER IF EXISTS trials_room_machine_stats"
        + (" ON trials" if op.get_bind().dialect.name == "postgresql" else "")
    )
    if op.get_bind().dialect.name == "postgresql":
        op.execute("DROP FUNCTION IF EXISTS trials_room_machine_stats()")
    op.drop_table("room_machine_stats")
