"""The SQL side: engine, table models and the Alembic-managed schema; a face, by
``formats.faces``'s rule.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_face

if TYPE_CHECKING:
    from server.db.copy import CopyError, copy_database
    from server.db.engine import (
        BEGIN_MODE,
        DEADLINE,
        create_async_db_engine,
        create_db_engine,
        sync_sequences,
        write_deadline,
        write_transaction,
    )
    from server.db.migrate import current_revision, head_revision, upgrade
    from server.db.models import (
        AuditEntry,
        BankRun,
        Base,
        Build,
        BuildBatch,
        Decision,
        Evaluation,
        Machine,
        Rating,
        Room,
        RoomMachineStats,
        RoomPicture,
        RunSettings,
        Token,
        TokenRoom,
        Trial,
        UiSession,
    )
    from server.db.upsert import insert_ignoring_conflicts
    from server.db.writerlock import WriterLock, sqlite_writer_lock


_WHERE = {
    "server.db.engine": (
        "BEGIN_MODE DEADLINE create_async_db_engine create_db_engine sync_sequences "
        "write_deadline write_transaction"
    ),
    "server.db.copy": "CopyError copy_database",
    "server.db.migrate": "current_revision head_revision upgrade",
    "server.db.models": (
        "AuditEntry BankRun Base Build BuildBatch Decision Evaluation Machine Rating Room "
        "RoomMachineStats RoomPicture RunSettings Token TokenRoom Trial UiSession"
    ),
    "server.db.upsert": "insert_ignoring_conflicts",
    "server.db.writerlock": "WriterLock sqlite_writer_lock",
}

__all__ = [
    "BEGIN_MODE",
    "DEADLINE",
    "AuditEntry",
    "BankRun",
    "Base",
    "Build",
    "BuildBatch",
    "CopyError",
    "Decision",
    "Evaluation",
    "Machine",
    "Rating",
    "Room",
    "RoomMachineStats",
    "RoomPicture",
    "RunSettings",
    "Token",
    "TokenRoom",
    "Trial",
    "UiSession",
    "WriterLock",
    "copy_database",
    "create_async_db_engine",
    "create_db_engine",
    "current_revision",
    "head_revision",
    "insert_ignoring_conflicts",
    "sqlite_writer_lock",
    "sync_sequences",
    "upgrade",
    "write_deadline",
    "write_transaction",
]

__getattr__ = lazy_face(__name__, _WHERE)
