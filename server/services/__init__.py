"""The service's work, as keyword-only functions on a connection; routes only wire them.

Code outside ``server.services`` imports these names from here, never from its modules. They are
imported on first use (PEP 562), so that importing the package costs nothing until a name is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats import lazy_attributes

if TYPE_CHECKING:
    from server.services.tokens import create_token
    from server.services.trials import Reported

_WHERE = {
    "Reported": "server.services.trials",
    "create_token": "server.services.tokens",
}

__all__ = [
    "Reported",
    "create_token",
]

__getattr__ = lazy_attributes(__name__, _WHERE)
