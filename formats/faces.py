"""The rule for package faces: a package's ``__init__`` declares its names and loads them lazily.

Code outside a package imports only from its face (``from server.db import Room``), never from
its modules; the face maps each name to the module that defines it and imports that module on
first use (PEP 562), so that importing a package costs nothing until a name is used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(package: str, where: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that imports ``where[name]`` and returns its ``name``."""

    def attribute(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(where[name]), name)

    return attribute
