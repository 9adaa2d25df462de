"""The robots' side: a typed client of the fleet server's API, the robots, the fleet runner and
the load test (see the README's architecture section); a face, by ``formats.faces``'s rule.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_face

if TYPE_CHECKING:
    from robot_client.fleet import (
        FleetResult,
        fleet_maps,
        folder_fleet_rooms,
        generated_rooms,
        run_fleet,
    )
    from robot_client.loadtest import closed_loop, run_load_test
    from robot_client.sim import SimPool

_WHERE = {
    "robot_client.fleet": "FleetResult fleet_maps folder_fleet_rooms generated_rooms run_fleet",
    "robot_client.loadtest": "closed_loop run_load_test",
    "robot_client.sim": "SimPool",
}

__all__ = [
    "FleetResult",
    "SimPool",
    "closed_loop",
    "fleet_maps",
    "folder_fleet_rooms",
    "generated_rooms",
    "run_fleet",
    "run_load_test",
]

__getattr__ = lazy_face(__name__, _WHERE)
