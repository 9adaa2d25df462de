"""The console's library pages: machines, the rating matrix, strategies."""

from __future__ import annotations

from fastapi import APIRouter

router = APIRouter(prefix="/ui", include_in_schema=False)
