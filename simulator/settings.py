"""The physical settings of a run: robot, sensors, tick and duration (SPEC, "The robot...")."""

from __future__ import annotations

import math
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from simulator.units import CELL_M

__all__ = ["CELL_M", "SimSettings"]


class SimSettings(BaseModel):
    """Every number that shapes a run; each is recorded in the results it produced.

    The defaults are SPEC's: a disk of radius 17.8 cm on 2.54 cm cells, 35.6 cm/s and 12 rad/s at
    most, three bump probes at half a radius and -45/0/+45 degrees, ticks of 0.05 s, 5-minute runs.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    cell_m: float = Field(CELL_M, gt=0, description="grid cell side, metres")
    robot_radius_m: float = Field(0.178, gt=0, description="robot disk radius, metres")
    max_speed_m_s: float = Field(0.356, gt=0, description="maximum linear speed, m/s")
    max_turn_rad_s: float = Field(12.0, gt=0, description="maximum turn rate, rad/s")
    tick_s: float = Field(0.05, gt=0, description="simulation tick, seconds")
    duration_s: float = Field(300.0, gt=0, description="run length, seconds")
    bump_angles_deg: tuple[float, ...] = Field(
        (-45.0, 0.0, 45.0), description="bump probe directions from the heading, degrees"
    )
    bump_distance_radii: float = Field(
        0.5, ge=0, description="bump probe distance from the centre, in robot radii"
    )
    spiral_speed: float = Field(
        1.0, ge=-1, le=1, description="linear speed of the spiral instruction, fraction of max"
    )

    @model_validator(mode="after")
    def _step_below_one_cell(self) -> SimSettings:
        if self.max_speed_m_s * self.tick_s >= self.cell_m:
            raise ValueError(
                "tick_s: one tick at max_speed_m_s must move the robot less than one cell "
                f"({self.max_speed_m_s * self.tick_s:.4f} m >= cell_m {self.cell_m} m)"
            )
        if self.n_ticks < 1:
            raise ValueError("duration_s: a run needs at least one tick")
        return self

    @property
    def radius_cells(self) -> float:
        """Robot radius in cells."""
        return self.robot_radius_m / self.cell_m

    @property
    def radius2_cells(self) -> int:
        """Largest squared cell distance under the disk: cells with d^2 <= this are covered."""
        return math.floor(self.radius_cells**2 + 1e-9)

    @property
    def n_ticks(self) -> int:
        """Number of ticks in a run."""
        return round(self.duration_s / self.tick_s)

    @property
    def n_bumps(self) -> int:
        """Number of bump sensors."""
        return len(self.bump_angles_deg)

    def record(self) -> dict[str, Any]:
        """The settings as a JSON-ready dict, for results."""
        return self.model_dump(mode="json")
