"""Where the suite finds the checkout and the real maps."""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FLOORPLANS = Path(
    os.environ.get("FLEETREC_FLOORPLANS", REPO.parent / "shared" / "data" / "floorplans")
)
