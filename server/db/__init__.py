"""The SQL side: engine, table models and the Alembic-managed schema.

Code outside ``server.db`` imports these names from here, never from its modules. They are
imported on first use (PEP 562), so that importing the package costs nothing until a name is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

if TYPE_CHECKING:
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
    "AuditEntry": "server.db.models",
    "BEGIN_MODE": "server.db.engine",
    "DEADLINE": "server.db.engine",
    "write_deadline": "server.db.engine",
    "BankRun": "server.db.models",
    "Base": "server.db.models",
    "Build": "server.db.models",
    "BuildBatch": "server.db.models",
    "Decision": "server.db.models",
    "Evaluation": "server.db.models",
    "Machine": "server.db.models",
    "Rating": "server.db.models",
    "Room": "server.db.models",
    "RoomMachineStats": "server.db.models",
    "RoomPicture": "server.db.models",
    "RunSettings": "server.db.models",
    "Token": "server.db.models",
    "TokenRoom": "server.db.models",
    "Trial": "server.db.models",
    "UiSession": "server.db.models",
    "WriterLock": "server.db.writerlock",
    "create_async_db_engine": "server.db.engine",
    "create_db_engine": "server.db.engine",
    "current_revision": "server.db.migrate",
    "head_revision": "server.db.migrate",
    "insert_ignoring_conflicts": "server.db.upsert",
    "sqlite_writer_lock": "server.db.writerlock",
    "sync_sequences": "server.db.engine",
    "upgrade": "server.db.migrate",
    "write_transaction": "server.db.engine",
}

__all__ = [
    "BEGIN_MODE",
    "DEADLINE",
    "AuditEntry",
    "BankRun",
    "Base",
    "Build",
    "BuildBatch",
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

__getattr__ = lazy_attributes(__name__, _WHERE)
