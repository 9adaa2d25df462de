"""The rule for package faces: a package's ``__init__`` declares its names and loads them lazily.

Code outside a package imports only from its face (``from server.db import Room``), never from
its modules; the face maps each name to the module that defines it and imports that module on
first use (PEP 562), so that importing a package costs nothing until a name is used.

A face is three declarations of the same names, each for its reader: the imports under
``TYPE_CHECKING`` (for the type checker), ``__all__`` (the declared interface, which
tests/test_quality.py reads) and the map for ``lazy_face`` (for the run), grouped by module.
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


def lazy_face(package: str, modules: Mapping[str, str]) -> Callable[[str], Any]:
    """``lazy_attributes`` of a map from each module to the names it defines, separated by white
    space (as ``collections.namedtuple`` takes its fields)."""
    return lazy_attributes(
        package, {n: module for module, names in modules.items() for n in names.split()}
    )
