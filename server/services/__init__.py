"""The service's work, as keyword-only functions on a connection; routes only wire them.

Code outside ``server.services`` imports these names from here, never from its modules. They are
imported on first use (PEP 562), so that importing the package costs nothing until a name is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

if TYPE_CHECKING:
    from server.services.audit import ACTIONS, list_audit, record
    from server.services.decisions import room_history, warm_up
    from server.services.fleet import (
        SORTS,
        RoomQuery,
        RoomSummary,
        SummaryCache,
        TrialCounts,
        count_rooms,
        room_summaries,
        room_summary,
    )
    from server.services.listings import RATING_COLUMNS, machine_rows, rating_rows, table_counts
    from server.services.machines import create_machine, machine_document
    from server.services.principals import NOT_YOURS, Principal
    from server.services.room_log import (
        last_trial_id,
        room_decisions,
        room_trial_rows,
        trial_count_and_last,
    )
    from server.services.rooms import (
        create_room,
        get_room,
        room_map_features,
        room_trials,
        set_strategy,
        visible_room,
    )
    from server.services.sessions import (
        create_session,
        csrf_ok,
        csrf_token,
        end_session,
        session_principal,
    )
    from server.services.tokens import (
        TokenInfo,
        authenticate,
        create_token,
        create_token_row,
        list_tokens,
        revoke_token,
    )
    from server.services.trials import Job, Reported, TrialBatch


_WHERE = {
    "ACTIONS": "server.services.audit",
    "Job": "server.services.trials",
    "NOT_YOURS": "server.services.principals",
    "Principal": "server.services.principals",
    "RATING_COLUMNS": "server.services.listings",
    "Reported": "server.services.trials",
    "RoomQuery": "server.services.fleet",
    "RoomSummary": "server.services.fleet",
    "SORTS": "server.services.fleet",
    "SummaryCache": "server.services.fleet",
    "TokenInfo": "server.services.tokens",
    "TrialBatch": "server.services.trials",
    "TrialCounts": "server.services.fleet",
    "authenticate": "server.services.tokens",
    "count_rooms": "server.services.fleet",
    "create_machine": "server.services.machines",
    "create_room": "server.services.rooms",
    "create_session": "server.services.sessions",
    "create_token": "server.services.tokens",
    "create_token_row": "server.services.tokens",
    "csrf_ok": "server.services.sessions",
    "csrf_token": "server.services.sessions",
    "end_session": "server.services.sessions",
    "get_room": "server.services.rooms",
    "last_trial_id": "server.services.room_log",
    "list_audit": "server.services.audit",
    "list_tokens": "server.services.tokens",
    "machine_document": "server.services.machines",
    "machine_rows": "server.services.listings",
    "rating_rows": "server.services.listings",
    "record": "server.services.audit",
    "revoke_token": "server.services.tokens",
    "room_decisions": "server.services.room_log",
    "room_history": "server.services.decisions",
    "room_map_features": "server.services.rooms",
    "room_summaries": "server.services.fleet",
    "room_summary": "server.services.fleet",
    "room_trial_rows": "server.services.room_log",
    "room_trials": "server.services.rooms",
    "session_principal": "server.services.sessions",
    "set_strategy": "server.services.rooms",
    "table_counts": "server.services.listings",
    "trial_count_and_last": "server.services.room_log",
    "visible_room": "server.services.rooms",
    "warm_up": "server.services.decisions",
}

__all__ = [
    "ACTIONS",
    "NOT_YOURS",
    "RATING_COLUMNS",
    "SORTS",
    "Job",
    "Principal",
    "Reported",
    "RoomQuery",
    "RoomSummary",
    "SummaryCache",
    "TokenInfo",
    "TrialBatch",
    "TrialCounts",
    "authenticate",
    "count_rooms",
    "create_machine",
    "create_room",
    "create_session",
    "create_token",
    "create_token_row",
    "csrf_ok",
    "csrf_token",
    "end_session",
    "get_room",
    "last_trial_id",
    "list_audit",
    "list_tokens",
    "machine_document",
    "machine_rows",
    "rating_rows",
    "record",
    "revoke_token",
    "room_decisions",
    "room_history",
    "room_map_features",
    "room_summaries",
    "room_summary",
    "room_trial_rows",
    "room_trials",
    "session_principal",
    "set_strategy",
    "table_counts",
    "trial_count_and_last",
    "visible_room",
    "warm_up",
]

__getattr__ = lazy_attributes(__name__, _WHERE)
