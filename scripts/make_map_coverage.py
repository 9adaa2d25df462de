"""The feature-space coverage check of docs/results/maps (run from anywhere; no simulation).

    python scripts/make_map_coverage.py [ROOMS] [HOMES]

Writes docs/results/maps/coverage.json: the share of the real maps of $FLEETREC_FLOORPLANS
(default data/floorplans)
lying beyond the database's own 95th-percentile nearest-neighbour distance, with the database of
ROOMS generated rooms (before) and of those rooms and HOMES generated homes (after).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleetrec.experiment.maps import coverage_check  # noqa: E402

# the full 168-map collection when FLEETREC_FLOORPLANS names it; else the 124 maps shipped here
FLOORPLANS = Path(os.environ.get("FLEETREC_FLOORPLANS", ROOT / "data" / "floorplans"))
OUT = ROOT / "docs" / "results" / "maps" / "coverage.json"


def main() -> None:
    """Run the check at the sizes given (default 300 rooms, 300 homes, seed 0)."""
    rooms, homes = (int(a) for a in (sys.argv[1:3] if len(sys.argv) > 2 else ("300", "300")))
    result = coverage_check(FLOORPLANS, seed=0, rooms=rooms, homes=homes)
    result["command"] = f"python scripts/make_map_coverage.py {rooms} {homes}"
    result["load_average"] = [round(x, 2) for x in os.getloadavg()]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: result[k] for k in ("before", "after", "seconds", "load_average")}))


if __name__ == "__main__":
    main()
