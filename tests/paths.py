"""Where the suite finds the checkout and the real maps."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# the redistributable real maps, shipped in the repository with their licences
FLOORPLANS = REPO / "data" / "floorplans"
