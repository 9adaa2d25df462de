"""The robots' hot path as batches: reports and decisions of many requests in one transaction.

A job is one ``POST /recommend`` (a decision for a room) or one ``POST /report`` (a run's
coverage and, with ``"next": true``, the room's next decision). ``TrialBatch`` runs the jobs the
group commit gathered: first every report (``store_reports``), then every decision
(``decide_many``), so that a report's next decision is chosen on a history that includes it, in
the same transaction: a trial costs at most one commit, shared with the batch.

The next decision of a report has an id derived from the report (``next_id``): a report sent
again (its answer was lost) is answered the decision stored the first time, not a new one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from sqlalchemy.ext.asyncio import AsyncConnection

from formats import RecommendResponse, ReportCreate, TrialRead
from server.errors import DomainError, UnauthorizedError
from server.groupcommit import Outcome
from server.library import LibraryCache
from server.services.decisions import Digests, Want, decide_many, new_id, next_id, stored_decisions
from server.services.principals import Principal
from server.services.reports import Stored, store_reports
from server.services.tokens import REVOKED, revoked_among
from server.settings import Settings


@dataclass(frozen=True)
class Job:
    """One request of the hot path: a room to decide for, or a report."""

    principal: Principal
    room_name: str | None = None
    report: ReportCreate | None = None


@dataclass(frozen=True)
class Reported:
    """What a report is answered: the trial (its ``next`` filled in) and whether it is new."""

    trial: TrialRead
    new: bool


def _next_key(report: ReportCreate, stored: Stored) -> str:
    if report.decision_id is not None:
        return next_id(report.decision_id)
    return next_id(f"{stored.room_id}/{report.report_id}")


class TrialBatch:
    """The group commit's batch function of the hot path (``GroupCommit(engine, TrialBatch())``)."""

    def __init__(self, library: LibraryCache, settings: Settings) -> None:
        self.library, self.settings = library, settings
        self.digests = Digests()

    async def __call__(self, conn: AsyncConnection, jobs: Sequence[Job]) -> list[Outcome]:
        """Every job's outcome: ``RecommendResponse``, ``Reported`` or a ``DomainError``.

        A job whose token was revoked before this transaction began is refused (401): the
        principals come from a cache, the revocations are read here."""
        library = await self.library.current()
        out: list[Outcome] = [None] * len(jobs)
        revoked = await revoked_among(
            conn, {j.principal.token_id for j in jobs if j.principal.token_id is not None}
        )
        live = [j.principal.token_id not in revoked for j in jobs]
        for i, ok in enumerate(live):
            if not ok:
                out[i] = UnauthorizedError(REVOKED)
        reports = [
            (i, j.report, j.principal)
            for i, j in enumerate(jobs)
            if j.report is not None and live[i]
        ]
        stored = await store_reports(conn, [(r, p) for _, r, p in reports])
        wants: list[tuple[int, Want]] = []
        again: dict[int, str] = {}  # repeated reports that asked for next: their next's id
        for (i, report, principal), s in zip(reports, stored, strict=True):
            out[i] = s
            if isinstance(s, Stored) and report.next:
                want = Want(s.trial.room_id, principal, _next_key(report, s))
                wants.append((i, want))
                if not s.new:
                    again[i] = want.decision_id
        for i, j in enumerate(jobs):
            if j.room_name is not None and live[i]:
                wants.append((i, Want(j.room_name, j.principal, new_id())))
        if again:  # a repeated report is answered the next decision it was given before
            found = await stored_decisions(conn, list(again.values()), self.digests)
            wants = [(i, w) for i, w in wants if w.decision_id not in found]
            for i, decision_id in again.items():
                if decision_id in found:
                    out[i] = self._with_next(out[i], found[decision_id])
        decided = await decide_many(
            conn, [w for _, w in wants], library=library, settings=self.settings,
            digests=self.digests,
        )  # fmt: skip
        for (i, _), d in zip(wants, decided, strict=True):
            out[i] = d if jobs[i].report is None else self._with_next(out[i], d)
        return [_reported(o) for o in out]

    @staticmethod
    def _with_next(stored: Outcome, decision: RecommendResponse | DomainError) -> Outcome:
        """A stored report with its next decision (one that could not be made: none)."""
        if not isinstance(stored, Stored) or not isinstance(decision, RecommendResponse):
            return stored
        return Stored(stored.trial.model_copy(update={"next": decision}), stored.new,
                      stored.room_id)  # fmt: skip


def _reported(outcome: Outcome) -> Outcome:
    if isinstance(outcome, Stored):
        return Reported(outcome.trial, outcome.new)
    assert isinstance(outcome, RecommendResponse | DomainError)
    return outcome
