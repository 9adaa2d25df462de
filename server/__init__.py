"""fleetrec server package (see the README's architecture section).

Code outside ``server`` imports these names from here, never from its modules. They are
imported on first use (PEP 562), so that importing the package costs nothing until a name is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

if TYPE_CHECKING:
    from server.app import create_app
    from server.echo import create_echo_app
    from server.library import fleet_means, fleet_rows, load_training
    from server.settings import Settings
    from server.supervisor import serve_workers

_WHERE = {
    "Settings": "server.settings",
    "create_app": "server.app",
    "create_echo_app": "server.echo",
    "fleet_means": "server.library",
    "fleet_rows": "server.library",
    "load_training": "server.library",
    "serve_workers": "server.supervisor",
}

__all__ = [
    "Settings",
    "create_app",
    "create_echo_app",
    "fleet_means",
    "fleet_rows",
    "load_training",
    "serve_workers",
]

__getattr__ = lazy_attributes(__name__, _WHERE)
