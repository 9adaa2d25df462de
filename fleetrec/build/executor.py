"""Where batches run: in this process, on a local pool over all cores, or on a Dask cluster.

All three take a function and its jobs and yield results as they finish; results carry their
batch number, so the order they finish in changes nothing in the database.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol, TypeVar

J = TypeVar("J")
R = TypeVar("R")


class Executor(Protocol):
    """Runs jobs somewhere and yields their results as they complete."""

    name: str
    workers: int

    def imap_unordered(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        """Yield ``fn(job)`` for every job, in completion order."""
        ...

    def close(self) -> None:
        """Release workers."""
        ...


class InlineExecutor:
    """Runs jobs one after the other in this process (``--workers 1``)."""

    name = "inline"
    workers = 1

    def imap_unordered(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        """Yield results in job order."""
        for job in jobs:
            yield fn(job)

    def close(self) -> None:
        """Nothing to release."""


def _start_worker() -> None:
    """A pool worker's start: one BLAS thread (the workers fill the cores), numba's kernels loaded.

    The limit is set on the BLAS libraries themselves (threadpoolctl), SciPy's loaded first so
    that it holds for them too; the kernels load here, off the clock of the first batch.
    """
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    from simulator import warm_up

    threadpool_limits(limits=1)
    warm_up()


class PoolExecutor:
    """A local pool of processes, with a bounded number of jobs in flight."""

    name = "pool"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers, mp_context=mp.get_context("spawn"), initializer=_start_worker
        )

    def imap_unordered(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        """Keep about three jobs per worker queued; yield each result when it is done."""
        pending: set[Future[R]] = set()
        it = iter(jobs)
        limit = 3 * self.workers
        for job in it:
            pending.add(self._pool.submit(fn, job))
            if len(pending) >= limit:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(self._pool.submit(fn, nxt))
                yield f.result()

    def close(self) -> None:
        """Shut the pool down."""
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Jobs on a Dask distributed cluster (``--scheduler ADDRESS``, or a client of ours)."""

    name = "dask"

    def __init__(self, address: str | None = None, client: Any = None) -> None:
        from distributed import Client

        self._own = client is None
        self.client = client if client is not None else Client(address)
        info = self.client.scheduler_info()
        self.workers = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()) or 1

    def imap_unordered(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        """Submit every job; yield results as the cluster finishes them."""
        from distributed import as_completed

        if not jobs:
            return
        futures = self.client.map(fn, list(jobs), pure=False)
        for future in as_completed(futures):
            yield future.result()
            future.release()

    def close(self) -> None:
        """Close the client if we opened it."""
        if self._own:
            self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor the command line asks for: Dask with a scheduler, else a pool or inline."""
    if scheduler:
        return DaskExecutor(scheduler)
    n = workers or os.cpu_count() or 1
    return InlineExecutor() if n == 1 else PoolExecutor(n)
