"""The file and wire formats every package shares, and the rule for seeds.

A leaf: it imports nothing of ours, and simulator, server, robot_client and fleetrec import it.

- ``formats.machine``: the machine document (``fleetrec.machine/1``): ``Machine``, its
  validation (``machine_problems``, ``MachineError``) and its JSON Schema (``json_schema``).
- ``formats.wire``: the HTTP bodies robots and the server share (strict requests, responses
  that ignore unknown fields, the error shape ``ErrorBody``).
- ``formats.seeds``: ``derive_seed`` and ``stream``.
"""

from formats.machine import (
    MACHINE_FORMAT,
    MAX_STATES,
    MAX_TIMERS,
    MAX_TRANSITIONS,
    Drive,
    Machine,
    MachineError,
    Spiral,
    State,
    Timer,
    Transition,
    json_schema,
    machine_problems,
)
from formats.seeds import (
    derive_seed,
    stream,
)
from formats.wire import (
    ID_PATTERN,
    MAX_ID,
    ErrorBody,
    MachineRead,
    MachineStats,
    RecommendRequest,
    RecommendResponse,
    ReportCreate,
    RequestBody,
    RoomId,
    RoomMetaBase,
    RoomRead,
    TokenCreate,
    TokenRead,
    TrialRead,
)

__all__ = [
    "ID_PATTERN",
    "MACHINE_FORMAT",
    "MAX_ID",
    "MAX_STATES",
    "MAX_TIMERS",
    "MAX_TRANSITIONS",
    "Drive",
    "ErrorBody",
    "Machine",
    "MachineError",
    "MachineRead",
    "MachineStats",
    "RecommendRequest",
    "RecommendResponse",
    "ReportCreate",
    "RequestBody",
    "RoomId",
    "RoomMetaBase",
    "RoomRead",
    "Spiral",
    "State",
    "Timer",
    "TokenCreate",
    "TokenRead",
    "Transition",
    "TrialRead",
    "derive_seed",
    "json_schema",
    "machine_problems",
    "stream",
]
