"""The file and wire formats every package shares, and the rule for seeds.

A leaf: it imports nothing of ours, and simulator, server, robot_client and fleetrec import it.

- ``formats.machine``: the machine document (``fleetrec.machine/1``): ``Machine``, its
  validation (``machine_problems``, ``MachineError``) and its JSON Schema (``json_schema``).
- ``formats.room``: the room file (``fleetrec.room/1``): ``encode_room``, ``decode_room``,
  ``RoomDocument`` and ``RoomError``; ``formats.documents.read_document`` reads a machine's or a
  room's file for both.
- ``formats.wire``: the HTTP bodies robots and the server share (strict requests, responses
  that ignore unknown fields, the error shape ``ErrorBody``).
- ``formats.seeds``: ``derive_seed``, ``stream`` and ``lazy_stream``.
- ``formats.splits``: ``Split`` and ``SPLITS``, the splits a room belongs to.
- ``formats.mapfeatures``: ``map_features`` of an occupancy grid (``FEATURE_NAMES``) and
  ``NeighbourScale``, the rule for a map outside the database's range (numpy only: the build
  computes training rooms' features with it, the server a registered map's).
- ``formats.occupancy``: ``decode_free_mask`` (PNG/PGM bytes) and ``resample_free``, the one
  rule for occupancy images (the simulator's rooms and the server's maps), and
  ``image_features`` (an image's features; ``features_json`` is how they are stored).

The names are imported on first use (PEP 562): the command line's parser takes ``SPLITS`` without
loading pydantic or numpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats.faces import lazy_attributes, lazy_face

if TYPE_CHECKING:
    from formats.documents import json_problem, parse_json, read_document
    from formats.errors import UserError
    from formats.machine import (
        MACHINE_FORMAT,
        Drive,
        Machine,
        MachineError,
        Spiral,
        json_schema,
        machine_problems,
    )
    from formats.mapfeatures import (
        FEATURE_NAMES,
        MapError,
        MapTooLargeError,
        NeighbourScale,
        features_from_json,
        features_json,
        map_features,
    )
    from formats.occupancy import decode_free_mask, image_features, resample_free
    from formats.room import RoomDocument, RoomError, decode_room, encode_room
    from formats.seeds import (
        Key,
        derive_seed,
        entropy,
        lazy_stream,
        stream,
    )
    from formats.splits import (
        SPLITS,
        Split,
    )
    from formats.wire import (
        MAX_ID,
        ErrorBody,
        MachineRead,
        MachineStats,
        RecommendRequest,
        RecommendResponse,
        ReportCreate,
        RequestBody,
        RoomId,
        RoomMap,
        RoomMetaBase,
        RoomRead,
        TokenCreate,
        TokenRead,
        TrialRead,
        is_label,
        is_room_id,
    )

_WHERE = {
    "formats.documents": "json_problem parse_json read_document",
    "formats.errors": "UserError",
    "formats.machine": (
        "Drive MACHINE_FORMAT Machine MachineError Spiral json_schema machine_problems"
    ),
    "formats.mapfeatures": (
        "FEATURE_NAMES MapError MapTooLargeError NeighbourScale features_from_json features_json "
        "map_features"
    ),
    "formats.occupancy": "decode_free_mask image_features resample_free",
    "formats.room": "RoomDocument RoomError decode_room encode_room",
    "formats.seeds": "Key derive_seed entropy lazy_stream stream",
    "formats.splits": "SPLITS Split",
    "formats.wire": (
        "ErrorBody MAX_ID MachineRead MachineStats RecommendRequest RecommendResponse "
        "ReportCreate RequestBody RoomId RoomMap RoomMetaBase RoomRead TokenCreate TokenRead "
        "TrialRead is_label is_room_id"
    ),
}

__all__ = [
    "FEATURE_NAMES",
    "MACHINE_FORMAT",
    "MAX_ID",
    "SPLITS",
    "Drive",
    "ErrorBody",
    "Key",
    "Machine",
    "MachineError",
    "MachineRead",
    "MachineStats",
    "MapError",
    "MapTooLargeError",
    "NeighbourScale",
    "RecommendRequest",
    "RecommendResponse",
    "ReportCreate",
    "RequestBody",
    "RoomDocument",
    "RoomError",
    "RoomId",
    "RoomMap",
    "RoomMetaBase",
    "RoomRead",
    "Spiral",
    "Split",
    "TokenCreate",
    "TokenRead",
    "TrialRead",
    "UserError",
    "decode_free_mask",
    "decode_room",
    "derive_seed",
    "encode_room",
    "entropy",
    "features_from_json",
    "features_json",
    "image_features",
    "is_label",
    "is_room_id",
    "json_problem",
    "json_schema",
    "lazy_attributes",
    "lazy_face",
    "lazy_stream",
    "machine_problems",
    "map_features",
    "parse_json",
    "read_document",
    "resample_free",
    "stream",
]

__getattr__ = lazy_face(__name__, _WHERE)
