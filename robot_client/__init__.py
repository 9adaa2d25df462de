"""fleetrec robot_client package (see the README's architecture section).

Code outside ``robot_client`` imports these names from here, never from its modules. They are
imported on first use (PEP 562), so that importing the package costs nothing until a name is used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from robot_client.fleet import FleetResult, folder_fleet_rooms, generated_rooms, run_fleet
    from robot_client.loadtest import closed_loop, loadtest
    from robot_client.sim import SimPool

_WHERE = {
    "FleetResult": "robot_client.fleet",
    "SimPool": "robot_client.sim",
    "closed_loop": "robot_client.loadtest",
    "folder_fleet_rooms": "robot_client.fleet",
    "generated_rooms": "robot_client.fleet",
    "loadtest": "robot_client.loadtest",
    "run_fleet": "robot_client.fleet",
}

__all__ = [
    "FleetResult",
    "SimPool",
    "closed_loop",
    "folder_fleet_rooms",
    "generated_rooms",
    "loadtest",
    "run_fleet",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'robot_client' has no attribute {name!r}")
    value = getattr(importlib.import_module(_WHERE[name]), name)
    globals()[name] = value  # importing robot_client.loadtest bound this name to the module
    return value
