"""The service's work, as keyword-only functions on a connection; routes only wire them. A face,
by ``formats.faces``'s rule.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_face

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
    from server.services.machines import (
        create_machine,
        machine_document,
        machines_without_diagram,
        store_diagram,
    )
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
        REVOKED,
        TokenInfo,
        authenticate,
        create_token,
        create_token_row,
        list_tokens,
        revoke_token,
        revoked_among,
    )
    from server.services.trials import Job, Reported, TrialBatch


_WHERE = {
    "server.services.audit": "ACTIONS list_audit record",
    "server.services.decisions": "room_history warm_up",
    "server.services.fleet": (
        "RoomQuery RoomSummary SORTS SummaryCache TrialCounts count_rooms room_summaries "
        "room_summary"
    ),
    "server.services.listings": "RATING_COLUMNS machine_rows rating_rows table_counts",
    "server.services.machines": (
        "create_machine machine_document machines_without_diagram store_diagram"
    ),
    "server.services.principals": "NOT_YOURS Principal",
    "server.services.room_log": "last_trial_id room_decisions room_trial_rows trial_count_and_last",
    "server.services.rooms": (
        "create_room get_room room_map_features room_trials set_strategy visible_room"
    ),
    "server.services.sessions": "create_session csrf_ok csrf_token end_session session_principal",
    "server.services.tokens": (
        "REVOKED TokenInfo authenticate create_token create_token_row list_tokens revoke_token "
        "revoked_among"
    ),
    "server.services.trials": "Job Reported TrialBatch",
}

__all__ = [
    "ACTIONS",
    "NOT_YOURS",
    "RATING_COLUMNS",
    "REVOKED",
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
    "machines_without_diagram",
    "rating_rows",
    "record",
    "revoke_token",
    "revoked_among",
    "room_decisions",
    "room_history",
    "room_map_features",
    "room_summaries",
    "room_summary",
    "room_trial_rows",
    "room_trials",
    "session_principal",
    "set_strategy",
    "store_diagram",
    "table_counts",
    "trial_count_and_last",
    "visible_room",
    "warm_up",
]

__getattr__ = lazy_face(__name__, _WHERE)
