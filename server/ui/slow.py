"""The console's slow work, one job at a time on a thread of its own, each job done once.

A ``Lane`` is one worker thread of a process for one kind of slow work (drawing charts,
reckoning the fleet's regret): never the event loop, never more than one job at a time, and
however many requests ask for the same job (by its key) while it runs, it runs once. A request
waits for its job a bounded time (``within``) and goes on without it if it is not done: the job
goes on, and a later request finds it kept where the job keeps its result. A job belongs to an
owner (an app's state): two apps in one process never share a job, and an app that stops waits
for its own (``settle``).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from typing import TypeVar

T = TypeVar("T")


class Lane:
    """One thread for one kind of slow work; jobs keyed by owner and key, each run once at a
    time."""

    def __init__(self, name: str) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=name)
        self._running: dict[tuple[int, str], Future[object]] = {}
        self._lock = threading.Lock()

    def submit(self, owner: object, key: str, job: Callable[[], T]) -> Future[T]:
        """``owner``'s job ``key``: the one running or queued, or ``job`` queued now."""
        k = (id(owner), key)
        with self._lock:
            future = self._running.get(k)
            if future is None:
                future = self._running[k] = self._pool.submit(job)
                future.add_done_callback(lambda _: self._running.pop(k, None))
        return future  # type: ignore[return-value]

    def settle(self, owner: object, timeout_s: float) -> None:
        """Wait (``timeout_s`` at most) for ``owner``'s jobs, running or queued: an app that
        stops waits for its own before it closes their database."""
        with self._lock:
            mine = [f for (o, _), f in self._running.items() if o == id(owner)]
        for future in mine:
            with contextlib.suppress(Exception):  # its failure is its request's to report
                future.result(timeout=timeout_s)

    def within(self, owner: object, key: str, job: Callable[[], T], timeout_s: float) -> T | None:
        """The job's result if it is done within ``timeout_s``, else None (it goes on)."""
        try:
            return self.submit(owner, key, job).result(timeout=timeout_s)
        except FutureTimeout:
            return None
