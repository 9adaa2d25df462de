"""The fleet server: the app, its settings, the library and R loaded from SQL, the workers'
supervisor (see the README's architecture section); a face, by ``formats.faces``'s rule.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_face

if TYPE_CHECKING:
    from server.app import create_app
    from server.echo import create_echo_app
    from server.library import fleet_means, fleet_rows, load_training
    from server.settings import Settings
    from server.supervisor import serve_workers
    from server.ui import draw_missing_diagrams

_WHERE = {
    "server.app": "create_app",
    "server.echo": "create_echo_app",
    "server.library": "fleet_means fleet_rows load_training",
    "server.settings": "Settings",
    "server.supervisor": "serve_workers",
    "server.ui": "draw_missing_diagrams",
}

__all__ = [
    "Settings",
    "create_app",
    "create_echo_app",
    "draw_missing_diagrams",
    "fleet_means",
    "fleet_rows",
    "load_training",
    "serve_workers",
]

__getattr__ = lazy_face(__name__, _WHERE)
