"""What a build did, phase by phase: the figures `fleetrec build --json` prints."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

OnCommit = Callable[[str, int], None]


@dataclass
class PhaseReport:
    """What one phase did in this invocation."""

    phase: str
    unit: str = "run"
    batches: int = 0
    resumed: int = 0
    runs: int = 0
    seconds: float = 0.0

    def record(self) -> dict[str, Any]:
        """JSON-ready figures."""
        rate = self.runs / self.seconds if self.seconds > 0 else 0.0
        return {
            "phase": self.phase,
            "unit": self.unit,
            "batches": self.batches,
            "batches_already_done": self.resumed,
            "runs": self.runs,
            "seconds": round(self.seconds, 3),
            "runs_per_s": round(rate, 1),  # rooms per second for the rooms phases
        }


@dataclass
class BuildReport:
    """Every phase's report, and whether this was a resumption."""

    resumed: bool
    phases: list[PhaseReport] = field(default_factory=list)

    def record(self) -> dict[str, Any]:
        """JSON-ready figures."""
        return {
            "resumed": self.resumed,
            "seconds": round(sum(p.seconds for p in self.phases), 3),
            "phases": [p.record() for p in self.phases],
        }
