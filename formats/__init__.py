"""The file and wire formats every package shares, and the rule for seeds.

A leaf: it imports nothing of ours, and simulator, server, robot_client and fleetrec import it.

- ``formats.machine``: the machine document (``fleetrec.machine/1``): ``Machine``, its
  validation (``machine_problems``, ``MachineError``) and its JSON Schema (``json_schema``).
- ``formats.wire``: the HTTP bodies robots and the server share (strict requests, responses
  that ignore unknown fields, the error shape ``ErrorBody``).
- ``formats.seeds``: ``derive_seed`` and ``stream``.
"""

from formats.machine import Machine, MachineError, json_schema, machine_problems
from formats.seeds import derive_seed, stream
from formats.wire import (
    ErrorBody,
    MachineRead,
    RecommendRequest,
    RecommendResponse,
    ReportCreate,
    RoomRead,
    TokenRead,
    TrialRead,
)

__all__ = [
    "ErrorBody",
    "Machine",
    "MachineError",
    "MachineRead",
    "RecommendRequest",
    "RecommendResponse",
    "ReportCreate",
    "RoomRead",
    "TokenRead",
    "TrialRead",
    "derive_seed",
    "json_schema",
    "machine_problems",
    "stream",
]
