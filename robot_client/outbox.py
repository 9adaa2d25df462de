"""A robot's durable outbox: every report is on disk before it is sent, until it is acknowledged.

One folder per robot: ``pending/`` holds reports not yet acknowledged, ``acked/`` those the
server stored. A report is written to a temporary file, flushed to disk and renamed into
``pending/`` (so a crash leaves it whole or absent); an acknowledgement renames it into
``acked/``. A robot that restarts sends ``pending/`` again first: the server stores each report
once (by its decision id), and the robot counts each once (a rename happens once).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path


@dataclass(frozen=True)
class PendingReport:
    """A run's result, waiting for the server's acknowledgement."""

    decision_id: str
    machine_id: int
    trial: int
    coverage: float


class Outbox:
    """The reports of one robot, on disk."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self._pending = self.folder / "pending"
        self._acked = self.folder / "acked"
        for d in (self._pending, self._acked):
            d.mkdir(parents=True, exist_ok=True)

    def put(self, report: PendingReport) -> None:
        """Store a report durably (before it is sent)."""
        path = self._pending / f"{report.decision_id}.json"
        tmp = path.with_suffix(".tmp")
        with tmp.open("w") as f:
            json.dump(asdict(report), f)
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(path)
        _sync_dir(self._pending)

    def ack(self, decision_id: str) -> None:
        """The server stored this report: move it out of the pending ones."""
        src = self._pending / f"{decision_id}.json"
        if src.exists():
            src.replace(self._acked / src.name)
            _sync_dir(self._acked)

    def pending(self) -> list[PendingReport]:
        """Reports not yet acknowledged, oldest trial first."""
        out = []
        for p in self._pending.glob("*.json"):
            out.append(PendingReport(**json.loads(p.read_text())))
        return sorted(out, key=lambda r: r.trial)

    def acked(self) -> list[PendingReport]:
        """Reports the server acknowledged."""
        return [PendingReport(**json.loads(p.read_text())) for p in self._acked.glob("*.json")]

    @property
    def acked_count(self) -> int:
        """How many reports the server acknowledged."""
        return sum(1 for _ in self._acked.glob("*.json"))


def _sync_dir(d: Path) -> None:
    fd = os.open(d, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class MemoryOutbox:
    """An outbox in memory, for robots whose runs need not outlive the process (the load test)."""

    def __init__(self) -> None:
        self._pending: dict[str, PendingReport] = {}
        self._acked: list[PendingReport] = []

    def put(self, report: PendingReport) -> None:
        """Hold a report until it is acknowledged."""
        self._pending[report.decision_id] = report

    def ack(self, decision_id: str) -> None:
        """The server stored this report."""
        report = self._pending.pop(decision_id, None)
        if report is not None:
            self._acked.append(report)

    def pending(self) -> list[PendingReport]:
        """Reports not yet acknowledged, oldest trial first."""
        return sorted(self._pending.values(), key=lambda r: r.trial)

    def acked(self) -> list[PendingReport]:
        """Reports the server acknowledged."""
        return list(self._acked)

    @property
    def acked_count(self) -> int:
        """How many reports the server acknowledged."""
        return len(self._acked)
