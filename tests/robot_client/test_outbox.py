"""The outbox keeps every report on disk until it is acknowledged, across restarts."""

from __future__ import annotations

from pathlib import Path

from robot_client.outbox import MemoryOutbox, Outbox, PendingReport


def test_reports_stay_pending_until_acknowledged_across_restarts(tmp_path: Path) -> None:
    box = Outbox(tmp_path / "robot")
    box.put(PendingReport("d2", 5, 2, 0.25))
    box.put(PendingReport("d1", 3, 1, 0.5))
    (tmp_path / "robot" / "pending" / "d3.tmp").write_text(
        '{"decision_id": "d3", "ma'
    )  # a crash mid-write
    again = Outbox(tmp_path / "robot")  # the robot restarts
    assert [r.decision_id for r in again.pending()] == ["d1", "d2"]
    again.ack("d1")
    again.ack("d1")  # acknowledging twice counts once
    again.ack("unknown")
    assert [r.decision_id for r in Outbox(tmp_path / "robot").pending()] == ["d2"]
    assert Outbox(tmp_path / "robot").acked_count == 1
    assert Outbox(tmp_path / "robot").acked() == [PendingReport("d1", 3, 1, 0.5)]


def test_the_memory_outbox_behaves_alike() -> None:
    box = MemoryOutbox()
    box.put(PendingReport("d2", 5, 2, 0.25))
    box.put(PendingReport("d1", 3, 1, 0.5))
    assert [r.decision_id for r in box.pending()] == ["d1", "d2"]
    box.ack("d1")
    box.ack("d1")
    assert box.acked_count == 1
    assert [r.decision_id for r in box.pending()] == ["d2"]
