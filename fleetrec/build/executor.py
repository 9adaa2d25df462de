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


def _warm_worker() -> None:
    """Load the numba kernel once per worker, off the clock of the first batch."""
    import numpy as np

    from simulator.machine import compile_machine
    from simulator.randmachine import random_machines
    from simulator.room import Room
    from simulator.run import simulate, simulate_batch
    from simulator.settings import SimSettings

    free = np.ones((40, 40), bool)
    free[:2] = free[-2:] = False
    free[:, :2] = free[:, -2:] = False
    s = SimSettings(duration_s=1.0)
    m = random_machines(1, 0)[0]
    simulate(Room(free), m, 0, s)
    simulate_batch(Room(free), [compile_machine(m, s.n_bumps, s.tick_s)], [(0, 0)], s)


class PoolExecutor:
    """A local pool of processes, with a bounded number of jobs in flight."""

    name = "pool"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        # one BLAS thread per worker: the workers already fill the cores
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers, mp_context=mp.get_context("spawn"), initializer=_warm_worker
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
        self.client = client if client is not None else Client(address)  # type: ignore[no-untyped-call]
        info = self.client.scheduler_info()
        self.workers = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()) or 1

    def imap_unordered(self, fn: Callable[[J], R], jobs: Sequence[J]) -> Iterator[R]:
        """Submit every job; yield results as the cluster finishes them."""
        from distributed import as_completed

        if not jobs:
            return
        futures = self.client.map(fn, list(jobs), pure=False)
        for future in as_completed(futures):  # type: ignore[no-untyped-call]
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
