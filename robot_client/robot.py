"""A robot of one room: recommend, fetch the machine, run it, report; until its trials are done.

A trial is one round trip: the report asks for the room's next decision (``"next": true``) and
the robot runs that one next; it calls ``POST /recommend`` only for its first trial, and when a
report's answer brought no decision. A decision names its machine's document by digest
(``machine_sha256``): the robot fetches a document only for a digest it does not keep.

Every run's result goes into the outbox before it is reported and leaves it only once the server
acknowledged it, so neither a robot killed nor a server down loses a run; reports left pending
are sent first when the robot starts again.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from formats import RecommendResponse
from robot_client.api import FleetClient
from robot_client.outbox import PendingReport

RunFn = Callable[[RecommendResponse, dict[str, Any]], Awaitable[float]]
"""Runs a decision's machine (its document) in the robot's room; returns the coverage."""


class OutboxLike(Protocol):
    """What a robot needs of its outbox (``Outbox`` on disk, ``MemoryOutbox``)."""

    def put(self, report: PendingReport) -> None: ...
    def ack(self, decision_id: str) -> None: ...
    def pending(self) -> list[PendingReport]: ...
    @property
    def acked_count(self) -> int: ...


@dataclass
class RobotLog:
    """What a robot did: its acknowledged reports (decision id, machine, coverage)."""

    room_id: str
    acked: list[tuple[str, int, float]] = field(default_factory=list)

    @property
    def trials(self) -> int:
        """Runs the server acknowledged."""
        return len(self.acked)


class Robot:
    """One room's robot; ``run()`` goes on until ``trials`` of its reports were acknowledged.

    ``fetch_machines=False`` skips fetching the machine's document (a load test's robot, which
    does not simulate); ``ask_next=False`` makes it a robot of before ``next`` (``POST
    /recommend`` then ``POST /report``, two round trips per trial).
    """

    def __init__(
        self, client: FleetClient, room_id: str, run: RunFn, outbox: OutboxLike, trials: int,
        on_trial: Callable[[str, PendingReport], None] | None = None, fetch_machines: bool = True,
        ask_next: bool = True,
    ) -> None:  # fmt: skip
        self.client, self.room_id, self._run = client, room_id, run
        self.fetch_machines, self.ask_next = fetch_machines, ask_next
        self.outbox, self.trials, self._on_trial = outbox, trials, on_trial
        self.log = RobotLog(room_id)
        self.next: RecommendResponse | None = None
        """The decision the last report's answer brought, run by the next step."""

    async def _deliver(self, report: PendingReport, want_next: bool = False) -> None:
        answer = await self.client.report(report.decision_id, report.coverage, next=want_next)
        self.next = answer.next
        self.outbox.ack(report.decision_id)
        self.log.acked.append((report.decision_id, report.machine_id, report.coverage))
        if self._on_trial is not None:
            self._on_trial(self.room_id, report)

    async def run(self, gate: asyncio.Semaphore | None = None) -> RobotLog:
        """Send what is pending, then run trials until enough were acknowledged.

        ``gate`` bounds how many robots are in a trial at once (the fleet's concurrency).
        """
        for report in self.outbox.pending():
            await self._deliver(report)
        while self.outbox.acked_count < self.trials:
            if gate is None:
                await self.step()
            else:
                async with gate:
                    await self.step()
        return self.log

    async def step(self) -> PendingReport:
        """One trial: the decision (the last answer's, or recommended), its machine (kept by
        digest), the run, the result kept, then reported with a request for the next decision.

        With ``trials`` set, the report of the last trial asks for no next decision (none would
        be run); ``trials=0`` (a load test) always asks.
        """
        d, self.next = self.next, None
        if d is None:
            d = await self.client.recommend(self.room_id)
        machine = (
            await self.client.machine(d.machine_id, d.machine_sha256) if self.fetch_machines
            else {}
        )  # fmt: skip
        coverage = await self._run(d, machine)
        report = PendingReport(d.decision_id, d.machine_id, d.trial, float(coverage))
        self.outbox.put(report)
        more = self.trials <= 0 or self.outbox.acked_count + 1 < self.trials
        await self._deliver(report, want_next=self.ask_next and more)
        return report
