"""Command-line options shared by commands: the simulation settings, each with its default."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from simulator.settings import SimSettings

_ALIASES = {"duration_s": ["--duration"], "tick_s": ["--tick"]}

SIM_FIELDS: tuple[tuple[str, float | tuple[float, ...], str], ...] = (
    ("cell_m", 0.0254, "grid cell side, metres"),
    ("robot_radius_m", 0.178, "robot disk radius, metres"),
    ("max_speed_m_s", 0.356, "maximum linear speed, m/s"),
    ("max_turn_rad_s", 12.0, "maximum turn rate, rad/s"),
    ("tick_s", 0.05, "simulation tick, seconds"),
    ("duration_s", 300.0, "run length, seconds"),
    ("bump_angles_deg", (-45.0, 0.0, 45.0), "bump probe directions from the heading, degrees"),
    ("bump_distance_radii", 0.5, "bump probe distance from the centre, in robot radii"),
    ("spiral_speed", 1.0, "linear speed of the spiral instruction, fraction of max"),
)
"""``SimSettings``' fields as (name, default, description), written out so that building the
parser (and ``--help``) imports no pydantic; a test holds them equal to the model's."""


def add_sim_settings(parser: argparse.ArgumentParser) -> None:
    """One option per ``SimSettings`` field (``--tick-s``...), default shown in ``--help``."""
    group = parser.add_argument_group("simulation settings")
    for name, default, description in SIM_FIELDS:
        flags = [*_ALIASES.get(name, []), "--" + name.replace("_", "-")]
        if isinstance(default, tuple):
            group.add_argument(
                *flags, dest=f"sim_{name}", default=None, metavar="A,B,...",
                help=f"{description} (default: {','.join(str(v) for v in default)})",
            )  # fmt: skip
        else:
            group.add_argument(
                *flags, dest=f"sim_{name}", type=float, default=None, metavar="X",
                help=f"{description} (default: {default})",
            )  # fmt: skip


def sim_settings_from(args: argparse.Namespace, **overrides: Any) -> SimSettings:
    """The settings the options ask for (unset options keep their defaults)."""
    from simulator.settings import SimSettings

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
