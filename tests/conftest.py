"""Shared fixtures: where the real maps live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FLOORPLANS = Path(
    os.environ.get("FLEETREC_FLOORPLANS", REPO.parent / "shared" / "data" / "floorplans")
)


@pytest.fixture(scope="session")
def floorplans_dir() -> Path:
    """The folder of real indoor maps (``../shared/data/floorplans`` beside the checkout)."""
    if not (FLOORPLANS / "index.csv").exists():
        pytest.fail(f"real maps not found at {FLOORPLANS} (set FLEETREC_FLOORPLANS)")
    return FLOORPLANS
