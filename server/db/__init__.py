"""The SQL side: engine, table models and the Alembic-managed schema.

Code outside ``server.db`` imports these names from here, never from its modules. They are
imported on first use (PEP 562), so that importing the package costs nothing until a name is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

if TYPE_CHECKING:
    from server.db.engine import create_db_engine, sync_sequences
    from server.db.migrate import current_revision, head_revision, upgrade
    from server.db.models import (
        BankRun,
        Build,
        BuildBatch,
        Decision,
        Machine,
        Rating,
        Room,
        RoomMachineStats,
        RoomPicture,
        RunSettings,
        Trial,
    )

_WHERE = {
    "BankRun": "server.db.models",
    "Build": "server.db.models",
    "BuildBatch": "server.db.models",
    "Decision": "server.db.models",
    "Machine": "server.db.models",
    "Rating": "server.db.models",
    "Room": "server.db.models",
    "RoomMachineStats": "server.db.models",
    "RoomPicture": "server.db.models",
    "RunSettings": "server.db.models",
    "Trial": "server.db.models",
    "create_db_engine": "server.db.engine",
    "current_revision": "server.db.migrate",
    "head_revision": "server.db.migrate",
    "sync_sequences": "server.db.engine",
    "upgrade": "server.db.migrate",
}

__all__ = [
    "BankRun",
    "Build",
    "BuildBatch",
    "Decision",
    "Machine",
    "Rating",
    "Room",
    "RoomMachineStats",
    "RoomPicture",
    "RunSettings",
    "Trial",
    "create_db_engine",
    "current_revision",
    "head_revision",
    "sync_sequences",
    "upgrade",
]

__getattr__ = lazy_attributes(__name__, _WHERE)
