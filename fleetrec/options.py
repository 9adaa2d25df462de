"""Command-line options shared by commands: the simulation settings, each with its default."""

from __future__ import annotations

import argparse
from typing import Any

from simulator.settings import SimSettings

_ALIASES = {"duration_s": ["--duration"], "tick_s": ["--tick"]}


def add_sim_settings(parser: argparse.ArgumentParser) -> None:
    """One option per ``SimSettings`` field (``--tick-s``...), default shown in ``--help``."""
    group = parser.add_argument_group("simulation settings")
    for name, field in SimSettings.model_fields.items():
        flags = [*_ALIASES.get(name, []), "--" + name.replace("_", "-")]
        default = field.default
        if isinstance(default, tuple):
            group.add_argument(
                *flags, dest=f"sim_{name}", default=None, metavar="A,B,...",
                help=f"{field.description} (default: {','.join(str(v) for v in default)})",
            )  # fmt: skip
        else:
            group.add_argument(
                *flags, dest=f"sim_{name}", type=float, default=None, metavar="X",
                help=f"{field.description} (default: {default})",
            )  # fmt: skip


def sim_settings_from(args: argparse.Namespace, **overrides: Any) -> SimSettings:
    """The settings the options ask for (unset options keep their defaults)."""
    values: dict[str, Any] = {}
    for name in SimSettings.model_fields:
        raw = getattr(args, f"sim_{name}", None)
        if raw is None:
            continue
        if isinstance(SimSettings.model_fields[name].default, tuple):
            values[name] = tuple(float(v) for v in str(raw).split(",") if v.strip())
        else:
            values[name] = raw
    values.update(overrides)
    return SimSettings(**values)
